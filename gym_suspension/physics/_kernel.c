/*
 * Compiled step of any vehicle of the family, generic in its sizes: the same arithmetic as
 * gym_suspension.physics.step.vehicle_step (the numpy reference it is tested against),
 * for B vehicles stored row by row (row r of an array at r * B).
 *
 *   y = C x + Du u + Dr r,  cost = sum W y^2 + w_f |u|^2,  x' = Ad x + Bd u + d,
 *   bump = any |y_susp| > rattle,  liftoff = any Tx x + Th r + Tv p > static load.
 *
 * BatchStep steps the vector env; ScalarStep is one vehicle of the single env, which also
 * builds the info dict and the state observation in C (in CPython the dict and the small
 * arrays cost more than the arithmetic). The info's "force" is the force applied at the
 * start of the step: the command, or with actuator lag (constant "lag") the force states
 * then, the command going to "force_command". BatchStep.episode_step does the same for the
 * vector env's common step. Every output row is a list of the nonzero terms of the
 * matrices (the "program", built once), summed in the reference step's order; blocks of
 * vehicles run it on vectors with the sums in registers, and the vehicles left over
 * (and the single env) run it one vehicle at a time. Both do the same operations per
 * vehicle in the same order, without FMA contraction, so the single and the vector env
 * agree bit for bit. The matrices come from the model, as a dict of float64 arrays made by
 * gym_suspension.physics.kernel.kernel_constants.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
/* As in _kernel.c: vector selects allowed, no FMA contraction (every width rounds alike). */
#pragma GCC optimize("no-trapping-math", "fp-contract=off")
#endif

/* One nonzero term of an output row: coefficient times row src of the sources, which are
 * X (rows 0..n-1), U (n..n+m-1), road heights r (n+m..n+m+q-1), velocities p (then q). */
typedef struct {
    int src;
    double a;
} Term;

typedef struct {
    int n, m, q, p, ns, road;            /* sizes; road: whether Dr or Th are nonzero */
    double *Ad, *Bd, *C, *Du, *Dr, *W, *Tx, *Th, *Tv, *static_load, *inv_scale, *max_force;
    double *susp_rows;                   /* (ns) indices of the suspension outputs, as doubles */
    double force_weight, reward_scale, rattle, limit, inv_road_rms;
    int road_obs;                        /* state observation: also the q road heights */
    int scalar_info;                     /* m = q = 1: force, road height/velocity as floats */
    int lag;                             /* actuator lag: the last m states are the forces */
    double *memory;                      /* one allocation holding every array above */
    Term *terms;                         /* the program: nonzero terms of every output row */
    int *first;                          /* row i's terms are terms[first[i] .. first[i + 1]) */
} Consts;

static const char *ARRAYS[] = {"Ad", "Bd", "C", "Du", "Dr", "W", "Tx", "Th", "Tv",
                               "static_load", "inv_scale", "max_force", "susp_rows"};
enum { N_ARRAYS = 13 };

static int
read_scalar(PyObject *dict, const char *key, double *out)
{
    PyObject *v = PyDict_GetItemString(dict, key);
    if (v == NULL) {
        PyErr_Format(PyExc_KeyError, "kernel constants lack %s", key);
        return -1;
    }
    *out = PyFloat_AsDouble(v);
    return PyErr_Occurred() ? -1 : 0;
}

/* The program: each output row's nonzero terms in the order of the reference step (y: C,
 * Du, Dr; tyre forces: Tx, Tv, Th; next state: Ad, Bd after d). Zeros are skipped: the
 * vehicles' matrices are sparse. */
static int
build_program(Consts *c)
{
    int n = c->n, m = c->m, q = c->q, p = c->p, rows = p + q + n;
    size_t most = (size_t)p * (n + m + q) + (size_t)q * (n + 2 * q) + (size_t)n * (n + m);
    c->terms = PyMem_Malloc((most + 1) * sizeof(Term));
    c->first = PyMem_Malloc((size_t)(rows + 1) * sizeof(int));
    if (c->terms == NULL || c->first == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    int t = 0, row = 0;
#define ADD(M, cols, i, base)                                                                  \
    for (int l = 0; l < (cols); l++)                                                           \
        if ((M)[(i) * (cols) + l] != 0.0) c->terms[t++] = (Term){(base) + l, (M)[(i) * (cols) + l]};
    for (int i = 0; i < p; i++) {
        c->first[row++] = t;
        ADD(c->C, n, i, 0);
        ADD(c->Du, m, i, n);
        if (c->road) ADD(c->Dr, q, i, n + m);
    }
    for (int i = 0; i < q; i++) {
        c->first[row++] = t;
        ADD(c->Tx, n, i, 0);
        ADD(c->Tv, q, i, n + m + q);
        if (c->road) ADD(c->Th, q, i, n + m);
    }
    for (int i = 0; i < n; i++) {
        c->first[row++] = t;
        ADD(c->Ad, n, i, 0);
        ADD(c->Bd, m, i, n);
    }
#undef ADD
    c->first[row] = t;
    return 0;
}

/* The sizes and matrices of gym_suspension.physics.kernel.kernel_constants. */
static int
read_consts(PyObject *dict, Consts *c)
{
    if (!PyDict_Check(dict)) {
        PyErr_SetString(PyExc_TypeError, "constants must be a dict");
        return -1;
    }
    double sizes[6];
    const char *names[6] = {"n", "m", "q", "p", "ns", "road"};
    for (int i = 0; i < 6; i++)
        if (read_scalar(dict, names[i], &sizes[i]) < 0) return -1;
    c->n = (int)sizes[0], c->m = (int)sizes[1], c->q = (int)sizes[2], c->p = (int)sizes[3];
    c->ns = (int)sizes[4], c->road = (int)sizes[5];
    if (read_scalar(dict, "force_weight", &c->force_weight) < 0 ||
        read_scalar(dict, "reward_scale", &c->reward_scale) < 0 ||
        read_scalar(dict, "rattle", &c->rattle) < 0 || read_scalar(dict, "limit", &c->limit) < 0 ||
        read_scalar(dict, "inv_road_rms", &c->inv_road_rms) < 0)
        return -1;
    double road_obs;
    if (read_scalar(dict, "road_obs", &road_obs) < 0) return -1;
    c->road_obs = (int)road_obs;
    double scalar_info = 0.0;
    if (PyDict_GetItemString(dict, "scalar_info") != NULL &&
        read_scalar(dict, "scalar_info", &scalar_info) < 0)
        return -1;
    c->scalar_info = (int)scalar_info;
    double lag = 0.0;
    if (PyDict_GetItemString(dict, "lag") != NULL && read_scalar(dict, "lag", &lag) < 0)
        return -1;
    c->lag = (int)lag;
    if (c->lag && c->m > c->n) {
        PyErr_SetString(PyExc_ValueError, "lag needs the m force states among the n states");
        return -1;
    }
    Py_ssize_t expect[N_ARRAYS] = {
        c->n * c->n, c->n * c->m, c->p * c->n, c->p * c->m, c->p * c->q, c->p,
        c->q * c->n, c->q * c->q, c->q * c->q, c->q, c->n, c->m, c->ns};
    Py_ssize_t total = 0;
    for (int i = 0; i < N_ARRAYS; i++) total += expect[i];
    c->memory = PyMem_Calloc((size_t)total + 1, sizeof(double));
    if (c->memory == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    double **slots[N_ARRAYS] = {&c->Ad, &c->Bd, &c->C, &c->Du, &c->Dr, &c->W, &c->Tx,
                                &c->Th, &c->Tv, &c->static_load, &c->inv_scale,
                                &c->max_force, &c->susp_rows};
    double *at = c->memory;
    for (int i = 0; i < N_ARRAYS; i++) {
        PyObject *obj = PyDict_GetItemString(dict, ARRAYS[i]);
        Py_buffer view;
        if (obj == NULL) {
            PyErr_Format(PyExc_KeyError, "kernel constants lack %s", ARRAYS[i]);
            return -1;
        }
        if (PyObject_GetBuffer(obj, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return -1;
        int ok = view.format != NULL && strcmp(view.format, "d") == 0 &&
                 view.len == expect[i] * (Py_ssize_t)sizeof(double);
        if (ok) memcpy(at, view.buf, (size_t)view.len);
        PyBuffer_Release(&view);
        if (!ok) {
            PyErr_Format(PyExc_ValueError, "kernel constant %s must be %zd C-contiguous float64",
                         ARRAYS[i], expect[i]);
            return -1;
        }
        *slots[i] = at;
        at += expect[i];
    }
    return build_program(c);
}

/* Free what read_consts allocated. */
static void
free_consts(Consts *c)
{
    PyMem_Free(c->memory);
    PyMem_Free(c->terms);
    PyMem_Free(c->first);
    c->memory = NULL;
    c->terms = NULL;
    c->first = NULL;
}

/* ----- memory aligned to cache lines --------------------------------------------------------
 * The blocks load and store whole vectors of 8 doubles (64 bytes): from a 16-byte aligned
 * address (malloc's, numpy's) each of them spans two cache lines. Work areas and the
 * arrays episode_step returns are aligned to ALIGN bytes; the Python side aligns the state,
 * the forces and the road tables likewise (gym_suspension.physics.kernel.aligned_empty).
 * At 4096 full cars on an AMD EPYC, the aligned work area alone took the step from
 * 219-268 us (depending on where malloc put it) to 212-226 us, and the aligned state
 * and tables then took it to 193-201 us. */
#define ALIGN 64

static void *
aligned_malloc(void *Py_UNUSED(ctx), size_t size)
{
    void *ptr = NULL;
    return posix_memalign(&ptr, ALIGN, size ? size : 1) == 0 ? ptr : NULL;
}

static void *
aligned_calloc(void *ctx, size_t count, size_t size)
{
    if (size != 0 && count > (size_t)-1 / size) return NULL;
    void *ptr = aligned_malloc(ctx, count * size);
    if (ptr != NULL) memset(ptr, 0, count * size);
    return ptr;
}

/* realloc keeps the contents but not the alignment: move them when it is lost. */
static void *
aligned_realloc(void *ctx, void *ptr, size_t size)
{
    void *moved = realloc(ptr, size ? size : 1);
    if (moved == NULL || (uintptr_t)moved % ALIGN == 0) return moved;
    void *fresh = aligned_malloc(ctx, size);
    if (fresh != NULL) memcpy(fresh, moved, size);
    free(moved);
    return fresh;
}

static void
aligned_free(void *Py_UNUSED(ctx), void *ptr, size_t Py_UNUSED(size))
{
    free(ptr);
}

/* numpy's allocation policy (NEP 49) while episode_step makes its arrays: they own their
 * data, freed by aligned_free whatever policy is active then. */
static PyDataMem_Handler aligned_handler = {
    "gym_suspension_aligned_64", 1,
    {NULL, aligned_malloc, aligned_calloc, aligned_realloc, aligned_free}};
static PyObject *aligned_policy; /* its capsule */

/* ----- the arithmetic of one step of B vehicles ------------------------------------------- */

/* One step's arrays. Inputs and X have rows S doubles apart (row l of X at X + l * S);
 * the outputs y are p separate rows; obs (optional) has n (+ q with the road heights at
 * the next step, r_next) float32 rows S apart. */
typedef struct {
    double *X;
    double *U; /* the forces: read, or (with actions) written from the actions */
    const double *d, *r, *pv, *r_next;
    double *const *y;
    double *cost;
    char *bump, *liftoff;
    float *obs;
    Py_ssize_t S;
    /* Optional (NULL): the actions (B, m), float32 if single, from which the step makes
     * the forces U (clipped to [-1, 1], times max_force) as it loads each block; and rows
     * (m, B), (q, B), (q, B) into which it copies the forces, road heights and velocities
     * of the info while they are in L1. The info's forces are the applied ones: U, or with
     * actuator lag the force states at the start of the step, the commands U then going
     * to info_command (m, B) when given. */
    const void *actions;
    int single;
    double *info_force, *info_height, *info_velocity, *info_command;
} Rows;

static float
scaled(const Consts *c, double x, int i)
{
    double z = x * c->inv_scale[i];
    z = z > c->limit ? c->limit : z;
    z = z < -c->limit ? -c->limit : z;
    return (float)z;
}

/* Row pointers of the sources (see Term) at vehicle j. */
static inline void
sources(const Consts *c, const Rows *R, Py_ssize_t j, const double **src)
{
    int n = c->n, m = c->m, q = c->q;
    Py_ssize_t S = R->S;
    for (int l = 0; l < n; l++) src[l] = R->X + l * S + j;
    for (int l = 0; l < m; l++) src[n + l] = R->U + l * S + j;
    for (int l = 0; l < q; l++) {
        src[n + m + l] = R->r + l * S + j;
        src[n + m + q + l] = R->pv + l * S + j;
    }
}

/* Actuator i's force of vehicle j from its action: clipped to [-1, 1], times max_force. */
static inline double
force_of(const Consts *c, const Rows *R, Py_ssize_t j, int i)
{
    Py_ssize_t at = j * c->m + i;
    double a = R->single ? (double)((const float *)R->actions)[at]
                         : ((const double *)R->actions)[at];
    a = a > 1.0 ? 1.0 : a;
    a = a < -1.0 ? -1.0 : a;
    return a * c->max_force[i];
}

/* The block's source rows [j0, j0 + W) into `local` (rows B apart share L1 sets: the sums
 * read them from there), src pointing at them. With actions, the force rows are made
 * from them instead (and stored into U); with info rows, the forces, road heights and
 * velocities go there too, from L1. */
static inline void
load_block(const Consts *c, const Rows *R, Py_ssize_t j0, int W, const double **src,
           double *restrict local)
{
    int n = c->n, m = c->m, q = c->q;
    Py_ssize_t S = R->S;
    for (int l = 0; l < n + m + 2 * q; l++) {
        double *restrict row = local + l * W;
        if (R->actions != NULL && l >= n && l < n + m) {
            int i = l - n;
            for (int j = 0; j < W; j++) row[j] = force_of(c, R, j0 + j, i);
            memcpy(R->U + i * S + j0, row, W * sizeof(double));
        } else {
            memcpy(row, src[l], W * sizeof(double));
        }
        src[l] = row;
    }
    if (R->info_force == NULL) return;
    int applied = c->lag ? n - m : n; /* first source row of the applied forces */
    for (int i = 0; i < m; i++)
        memcpy(R->info_force + i * S + j0, src[applied + i], W * sizeof(double));
    if (R->info_command != NULL)
        for (int i = 0; i < m; i++)
            memcpy(R->info_command + i * S + j0, src[n + i], W * sizeof(double));
    for (int i = 0; i < q; i++) {
        memcpy(R->info_height + i * S + j0, src[n + m + i], W * sizeof(double));
        memcpy(R->info_velocity + i * S + j0, src[n + m + q + i], W * sizeof(double));
    }
}

/* Vehicle j alone: the reference order of operations (see the blocks below). work: n + q. */
static void
step_one(const Consts *c, const Rows *R, Py_ssize_t j, double *restrict work)
{
    int n = c->n, m = c->m, q = c->q, p = c->p;
    Py_ssize_t S = R->S;
    const Term *T = c->terms;
    const int *first = c->first;
    const double *src[n + m + 2 * q];
    sources(c, R, j, src);
    if (R->actions != NULL)
        for (int i = 0; i < m; i++) R->U[i * S + j] = force_of(c, R, j, i);
    if (R->info_force != NULL) { /* before the state moves on: see Rows */
        const double *applied = c->lag ? R->X + (n - m) * S : R->U;
        for (int i = 0; i < m; i++) R->info_force[i * S + j] = applied[i * S + j];
        if (R->info_command != NULL)
            for (int i = 0; i < m; i++) R->info_command[i * S + j] = R->U[i * S + j];
        for (int i = 0; i < q; i++) {
            R->info_height[i * S + j] = R->r[i * S + j];
            R->info_velocity[i * S + j] = R->pv[i * S + j];
        }
    }
    double cost = 0.0;
    for (int i = 0; i < p; i++) {
        double acc = 0.0;
        for (int t = first[i]; t < first[i + 1]; t++) acc += T[t].a * *src[T[t].src];
        R->y[i][j] = acc;
        cost += c->W[i] * (acc * acc);
    }
    for (int i = 0; i < m; i++) {
        double u = *src[n + i];
        cost += c->force_weight * (u * u);
    }
    R->cost[j] = cost;
    char bump = 0, liftoff = 0;
    for (int s = 0; s < c->ns; s++) bump |= (char)(fabs(R->y[(int)c->susp_rows[s]][j]) > c->rattle);
    for (int i = 0; i < q; i++) {
        double acc = 0.0;
        for (int t = first[p + i]; t < first[p + i + 1]; t++) acc += T[t].a * *src[T[t].src];
        liftoff |= (char)(acc > c->static_load[i]);
    }
    R->bump[j] = bump;
    R->liftoff[j] = liftoff;
    double *restrict next = work;
    for (int i = 0; i < n; i++) {
        double acc = R->d[i * S + j];
        for (int t = first[p + q + i]; t < first[p + q + i + 1]; t++)
            acc += T[t].a * *src[T[t].src];
        next[i] = acc;
    }
    for (int i = 0; i < n; i++) R->X[i * S + j] = next[i];
    if (R->obs != NULL) {
        for (int i = 0; i < n; i++) R->obs[i * S + j] = scaled(c, next[i], i);
        if (R->r_next != NULL)
            for (int i = 0; i < q; i++)
                R->obs[(n + i) * S + j] = (float)(R->r_next[i * S + j] * c->inv_road_rms);
    }
}

/* Blocks of LANES * VECS vehicles: each row's sums over its terms held in VECS vectors of
 * registers. One instance per vector width (AVX-512, AVX2, SSE2; 64, 16 and 8 vehicles),
 * chosen once at import; every
 * instance does per vehicle the operations of step_one, in its order. */
#define MAX_BLOCK 64 /* vehicles per block of the widest instance */

#define DEFINE_STEP_BLOCKS(NAME, TARGET, LANES, VECS)                                         \
    typedef double NAME##_vec __attribute__((vector_size(LANES * sizeof(double))));           \
    TARGET static void NAME(const Consts *c, const Rows *R, Py_ssize_t b_first,               \
                            Py_ssize_t b_end, double *restrict work)                          \
    {                                                                                         \
        typedef NAME##_vec vec;                                                               \
        enum { W = LANES * VECS };                                                            \
        int n = c->n, m = c->m, q = c->q, p = c->p;                                           \
        Py_ssize_t S = R->S;                                                                  \
        const Term *T = c->terms;                                                             \
        const int *first = c->first;                                                          \
        const double *src[n + m + 2 * q];                                                     \
        double *restrict next = work;                                                         \
        double *restrict tire = work + n * W;                                                 \
        double *restrict local = work + (n + q) * W;                                          \
        vec acc[VECS], cost[VECS], zero = {0};                                                \
        for (Py_ssize_t b = b_first; b < b_end; b++) {                                        \
            Py_ssize_t j0 = b * W, ahead = b + 1 < b_end ? j0 + W : -1;                       \
            sources(c, R, j0, src);                                                           \
            if (ahead >= 0) prefetch_block(c, R, ahead, W);                                   \
            load_block(c, R, j0, W, src, local);                                              \
            for (int v = 0; v < VECS; v++) cost[v] = zero;                                    \
            for (int i = 0; i < p + q + n; i++) {                                             \
                if (ahead >= 0 && i < n + 2 * q) { /* the next block's table row i */         \
                    const double *t = table_row(c, R, i) + ahead;                             \
                    for (int off = 0; off < W; off += 8) __builtin_prefetch(t + off, 0, 2);   \
                }                                                                             \
                if (i < p + q)                                                                \
                    for (int v = 0; v < VECS; v++) acc[v] = zero;                             \
                else                                                                          \
                    for (int v = 0; v < VECS; v++)                                            \
                        memcpy(&acc[v], R->d + (i - p - q) * S + j0 + v * LANES, sizeof(vec));\
                for (int t = first[i]; t < first[i + 1]; t++) {                               \
                    const double *s = src[T[t].src];                                          \
                    vec a = zero + T[t].a, x;                                                 \
                    for (int v = 0; v < VECS; v++) {                                          \
                        memcpy(&x, s + v * LANES, sizeof x);                                  \
                        acc[v] += a * x;                                                      \
                    }                                                                         \
                }                                                                             \
                double *out = i < p ? R->y[i] + j0                                            \
                                    : (i < p + q ? tire + (i - p) * W : next + (i - p - q) * W); \
                for (int v = 0; v < VECS; v++) memcpy(out + v * LANES, &acc[v], sizeof(vec)); \
                if (i < p) {                                                                  \
                    vec w = zero + c->W[i];                                                   \
                    for (int v = 0; v < VECS; v++) cost[v] += w * (acc[v] * acc[v]);          \
                }                                                                             \
            }                                                                                 \
            vec fw = zero + c->force_weight, u;                                               \
            for (int i = 0; i < m; i++)                                                       \
                for (int v = 0; v < VECS; v++) {                                              \
                    memcpy(&u, src[n + i] + v * LANES, sizeof u);                             \
                    cost[v] += fw * (u * u);                                                  \
                }                                                                             \
            for (int v = 0; v < VECS; v++)                                                    \
                memcpy(R->cost + j0 + v * LANES, &cost[v], sizeof(vec));                      \
            finish_block(c, R, j0, W, tire, next);                                            \
        }                                                                                     \
    }

/* Ask for the rows the next block (from j0) writes and reads, except the road tables,
 * while this one is computed: X, U and the outputs y, which stay in the caches from step
 * to step. Into L2 (locality 2), not L1: the rows of the block in work fill most of L1
 * (8-15 % faster than L1 prefetches at 4096 full cars, measured on an AMD EPYC). */
static inline void
prefetch_block(const Consts *c, const Rows *R, Py_ssize_t j0, int W)
{
    int n = c->n, m = c->m, p = c->p;
    Py_ssize_t S = R->S;
    for (int off = 0; off < W; off += 8) {
        for (int l = 0; l < n; l++) __builtin_prefetch(R->X + l * S + j0 + off, 1, 2);
        for (int l = 0; l < m; l++) __builtin_prefetch(R->U + l * S + j0 + off, 0, 2);
        for (int i = 0; i < p; i++) __builtin_prefetch(R->y[i] + j0 + off, 1, 2);
    }
}

/* The road tables' rows (d, then r, then p: n + 2q rows), read once per episode and so
 * from memory: the block loop asks for row t of the next block's while it computes its
 * own row t. Asked for at the start of the block with the other rows, the ~400 lines of a
 * full car's block queue up and the block waits for its table rows: spread out, the step
 * of 4096 full cars took 1.2-1.4x less time (A/B in one process, AMD EPYC). */
static inline const double *
table_row(const Consts *c, const Rows *R, int t)
{
    int n = c->n, q = c->q;
    Py_ssize_t S = R->S;
    if (t < n) return R->d + t * S;
    return t < n + q ? R->r + (t - n) * S : R->pv + (t - n - q) * S;
}

/* The flags, the new state and the observation of the block of vehicles [j0, j0 + W). */
static inline void
finish_block(const Consts *c, const Rows *R, Py_ssize_t j0, int W, const double *restrict tire,
             const double *restrict next)
{
    int n = c->n, q = c->q;
    Py_ssize_t S = R->S;
    /* The constants in locals: stores through char pointers may alias them (the loops
     * would reload them at every vehicle, and not vectorise). */
    char *restrict bump = R->bump + j0, *restrict liftoff = R->liftoff + j0;
    const double rattle = c->rattle;
    for (int j = 0; j < W; j++) bump[j] = liftoff[j] = 0;
    for (int s = 0, ns = c->ns; s < ns; s++) {
        const double *restrict ys = R->y[(int)c->susp_rows[s]] + j0;
        for (int j = 0; j < W; j++) bump[j] |= (char)(fabs(ys[j]) > rattle);
    }
    for (int i = 0; i < q; i++) {
        const double *restrict ti = tire + i * W;
        const double load = c->static_load[i];
        for (int j = 0; j < W; j++) liftoff[j] |= (char)(ti[j] > load);
    }
    for (int i = 0; i < n; i++) memcpy(R->X + i * S + j0, next + i * W, W * sizeof(double));
    if (R->obs == NULL) return;
    for (int i = 0; i < n; i++) {
        const double *restrict x = next + i * W;
        float *restrict z = R->obs + i * S + j0;
        double s = c->inv_scale[i], hi = c->limit, lo = -c->limit;
        for (int j = 0; j < W; j++) {
            double v = x[j] * s;
            v = v > hi ? hi : v;
            v = v < lo ? lo : v;
            z[j] = (float)v;
        }
    }
    if (R->r_next != NULL)
        for (int i = 0; i < q; i++) {
            const double *restrict h = R->r_next + i * S + j0;
            float *restrict z = R->obs + (n + i) * S + j0;
            const double inv_rms = c->inv_road_rms;
            for (int j = 0; j < W; j++) z[j] = (float)(h[j] * inv_rms);
        }
}

#if defined(__GNUC__) && defined(__x86_64__)
DEFINE_STEP_BLOCKS(blocks_avx512, __attribute__((target("avx512f"))), 8, 8)
DEFINE_STEP_BLOCKS(blocks_avx2, __attribute__((target("avx2"))), 4, 4)
#endif
DEFINE_STEP_BLOCKS(blocks_base, , 2, 4)

typedef void (*BlocksFn)(const Consts *, const Rows *, Py_ssize_t, Py_ssize_t, double *);
static BlocksFn step_blocks = blocks_base;
static int block_size = 8;

/* Use the instance of `bits` (512, 256 or 128); -1 if this CPU cannot run it. */
static int
use_width(long bits)
{
#if defined(__GNUC__) && defined(__x86_64__)
    __builtin_cpu_init();
    if (bits == 512 && __builtin_cpu_supports("avx512f")) {
        step_blocks = blocks_avx512, block_size = 64;
        return 0;
    }
    if (bits == 256 && __builtin_cpu_supports("avx2")) {
        step_blocks = blocks_avx2, block_size = 16;
        return 0;
    }
#endif
    if (bits != 128) return -1;
    step_blocks = blocks_base, block_size = 8;
    return 0;
}

/* The widest instance this CPU runs. */
static void
choose_blocks(void)
{
    if (use_width(512) < 0 && use_width(256) < 0) use_width(128);
}

/* vector_width([bits]) -> the width in use; with bits, switch to it first (tests compare
 * the instances: they must agree bit for bit). */
static PyObject *
vector_width(PyObject *Py_UNUSED(module), PyObject *args)
{
    long bits = 0;
    if (!PyArg_ParseTuple(args, "|l", &bits)) return NULL;
    if (bits != 0 && use_width(bits) < 0) {
        PyErr_Format(PyExc_ValueError,
                     "vector width must be 512, 256 or 128 bits and run on this CPU, got %ld",
                     bits);
        return NULL;
    }
    return PyLong_FromLong(block_size == 64 ? 512 : (block_size == 16 ? 256 : 128));
}

/* One call's work: the step of the B = R->S vehicles and, for episode_step, what it
 * reports per vehicle (NULL pointers for the plain step). */
typedef struct {
    const Consts *c;
    const Rows *R;
    double *time, *reward; /* (B) each */
    char *terminated, *truncated;
    double t, neg_scale;
    int stop_on_bump, stop_on_liftoff, ended;
} Job;

/* The vehicles [j0, j1) of the job, j0 a multiple of the block size: their blocks, the
 * vehicles left over one by one (when j1 = B), then their per-vehicle reports. Whether
 * any of them ended its episode. Spans of one job touch disjoint columns only. */
static int
run_span(const Job *job, Py_ssize_t j0, Py_ssize_t j1, double *restrict work)
{
    const Consts *c = job->c;
    const Rows *R = job->R;
    Py_ssize_t B = R->S, whole = B / block_size * block_size;
    Py_ssize_t b_end = (j1 < B ? j1 : whole) / block_size;
    if (b_end > j0 / block_size) step_blocks(c, R, j0 / block_size, b_end, work);
    if (j1 == B)
        for (Py_ssize_t j = whole > j0 ? whole : j0; j < B; j++) step_one(c, R, j, work);
    if (job->time == NULL) return 0;
    /* Local restrict pointers: through job-> every char store would reload them. */
    double *restrict time = job->time, *restrict reward = job->reward;
    char *restrict terminated = job->terminated, *restrict truncated = job->truncated;
    const double *restrict cost = R->cost;
    const char *restrict bump = R->bump, *restrict liftoff = R->liftoff;
    const double t = job->t, neg_scale = job->neg_scale;
    const char on_bump = (char)job->stop_on_bump, on_liftoff = (char)job->stop_on_liftoff;
    const char ended = (char)job->ended;
    char any = ended;
    for (Py_ssize_t j = j0; j < j1; j++) {
        time[j] = t;
        reward[j] = neg_scale * cost[j];
        char stop = (char)((bump[j] & on_bump) | (liftoff[j] & on_liftoff));
        terminated[j] = stop;
        truncated[j] = ended;
        any |= stop;
    }
    return any;
}

/* Doubles of the work area of one thread: next, tire and the block's copied rows. */
static size_t
work_doubles(const Consts *c)
{
    return (size_t)(2 * c->n + c->m + 3 * c->q) * MAX_BLOCK;
}

/* ----- a second thread for large batches ---------------------------------------------------
 * A batch of at least SPLIT_VEHICLES vehicles is cut into chunks of CHUNK_BLOCKS blocks
 * that the calling thread and a helper thread (one per BatchStep, started at its first
 * large batch) take in turn from a shared counter, both with the GIL released. Each
 * vehicle's arithmetic is the same whichever thread runs it, so the results do not depend
 * on the thread count or on who took which chunk. When the helper is late (asleep, or its
 * core busy with another process) the calling thread takes the chunks itself: two
 * threads never wait for each other longer than one chunk. At 4096 full cars the step is
 * bound by memory traffic, which a second core adds to. The count is set by threads()
 * (gym_suspension.physics.kernel sets it at import from GYM_SUSPENSION_THREADS; default 1:
 * on a virtual machine whose host preempts the helper mid-chunk, the caller waits for it). */
#define SPLIT_VEHICLES 1024
#define CHUNK_BLOCKS 2
/* After a job the helper spins for the next one for SPIN_NS, then sleeps on a condition
 * variable: waking a sleeping thread costs about 100 us on a virtual machine, while a
 * vector env in a loop is stepped again within tens of microseconds. */
#define SPIN_NS 50000
static int max_threads = 1;

typedef struct {
    const Job *job;
    Py_ssize_t chunks;      /* chunk c: vehicles [c * size, (c + 1) * size), the last to B */
    Py_ssize_t size;
    atomic_long next;       /* the next chunk to take */
    atomic_int any;         /* whether a vehicle ended its episode */
} Chunks;

typedef struct {
    pthread_t thread;
    pthread_mutex_t lock;
    pthread_cond_t wake;
    pid_t owner;            /* the process that started it: a forked child starts its own */
    _Atomic(Chunks *) slot; /* a posted job the helper has not taken yet, or NULL */
    atomic_long taken, finished; /* jobs the helper took, and finished */
    atomic_int sleeping, quit;
    double *work;
} Helper;

static void
run_chunks(Chunks *w, double *work)
{
    for (;;) {
        Py_ssize_t c = atomic_fetch_add(&w->next, 1);
        if (c >= w->chunks) return;
        Py_ssize_t j0 = c * w->size, j1 = c + 1 == w->chunks ? w->job->R->S : j0 + w->size;
        if (run_span(w->job, j0, j1, work)) atomic_store(&w->any, 1);
    }
}

static long
now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long)ts.tv_sec * 1000000000L + ts.tv_nsec;
}

static inline void
cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

static void *
helper_main(void *arg)
{
    Helper *h = arg;
    for (;;) {
        long until = now_ns() + SPIN_NS;
        Chunks *w;
        for (int i = 1; (w = atomic_exchange(&h->slot, NULL)) == NULL; i++) {
            if (atomic_load(&h->quit)) return NULL;
            cpu_relax();
            if (i % 256 == 0 && now_ns() > until) {
                /* sleeping, then a post: seq_cst on both sides, so either this thread
                 * sees the job or the poster sees `sleeping` and signals */
                pthread_mutex_lock(&h->lock);
                atomic_store(&h->sleeping, 1);
                while (atomic_load(&h->slot) == NULL && !atomic_load(&h->quit))
                    pthread_cond_wait(&h->wake, &h->lock);
                atomic_store(&h->sleeping, 0);
                pthread_mutex_unlock(&h->lock);
            }
        }
        atomic_fetch_add(&h->taken, 1);
        run_chunks(w, h->work);
        atomic_fetch_add(&h->finished, 1);
    }
}

static void
helper_wake(Helper *h)
{
    if (atomic_load(&h->sleeping)) {
        pthread_mutex_lock(&h->lock);
        pthread_cond_signal(&h->wake);
        pthread_mutex_unlock(&h->lock);
    }
}

/* A started helper with a work area of `work_doubles`, or NULL (then one thread runs all). */
static Helper *
helper_start(size_t work_doubles)
{
    Helper *h = calloc(1, sizeof(Helper));
    if (h == NULL) return NULL;
    h->work = aligned_malloc(NULL, work_doubles * sizeof(double));
    h->owner = getpid();
    if (h->work == NULL || pthread_mutex_init(&h->lock, NULL) != 0) goto fail;
    if (pthread_cond_init(&h->wake, NULL) != 0) goto fail;
    if (pthread_create(&h->thread, NULL, helper_main, h) != 0) goto fail;
    return h;
fail:
    free(h->work);
    free(h);
    return NULL;
}

static void
helper_stop(Helper *h)
{
    if (h == NULL) return;
    if (h->owner != getpid()) return; /* a forked child's copy: its thread never existed */
    atomic_store(&h->quit, 1);
    pthread_mutex_lock(&h->lock);
    pthread_cond_signal(&h->wake);
    pthread_mutex_unlock(&h->lock);
    pthread_join(h->thread, NULL);
    pthread_mutex_destroy(&h->lock);
    pthread_cond_destroy(&h->wake);
    free(h->work);
    free(h);
}

/* The job, in chunks shared with the helper for a large batch. */
static int
run_job(const Job *job, double *work, Helper **helper, size_t work_doubles)
{
    Py_ssize_t B = job->R->S, blocks = B / block_size;
    if (max_threads < 2 || B < SPLIT_VEHICLES || blocks < 2 * CHUNK_BLOCKS)
        return run_span(job, 0, B, work);
    Helper *h = *helper;
    if (h != NULL && h->owner != getpid()) h = NULL; /* after a fork: the copy is dropped */
    if (h == NULL) h = *helper = helper_start(work_doubles);
    if (h == NULL) return run_span(job, 0, B, work);
    Chunks w = {.job = job, .chunks = blocks / CHUNK_BLOCKS, .size = CHUNK_BLOCKS * block_size};
    atomic_init(&w.next, 0);
    atomic_init(&w.any, 0);
    long before = atomic_load(&h->taken);
    atomic_store(&h->slot, &w);
    helper_wake(h);
    run_chunks(&w, work);
    if (atomic_exchange(&h->slot, NULL) == NULL) { /* the helper took it: let it finish */
        for (int i = 1; atomic_load(&h->finished) <= before; i++) {
            cpu_relax();
            if (i % 1024 == 0) sched_yield(); /* it may share this core */
        }
    }
    return atomic_load(&w.any);
}

/* threads([count]) -> the threads a large batch may use; with count (1 or 2), set it. */
static PyObject *
threads(PyObject *Py_UNUSED(module), PyObject *args)
{
    long count = 0;
    if (!PyArg_ParseTuple(args, "|l", &count)) return NULL;
    if (count != 0) {
        if (count != 1 && count != 2) {
            PyErr_Format(PyExc_ValueError, "threads must be 1 or 2, got %ld", count);
            return NULL;
        }
        max_threads = (int)count;
    }
    return PyLong_FromLong(max_threads);
}

/* ValueError naming the first vehicles (up to 8) with a non-finite action; 0 if none. */
/* Whether any of the `count` actions is NaN or infinite: all exponent bits set. Integer
 * tests, which vectorise (the per-vehicle scan below does not: it stops early). */
static int
any_non_finite(const void *actions, int single, Py_ssize_t count)
{
    unsigned int found = 0;
    if (single) {
        const unsigned char *bytes = actions;
        for (Py_ssize_t i = 0; i < count; i++) {
            uint32_t bits;
            memcpy(&bits, bytes + 4 * i, 4);
            found |= (bits & 0x7f800000u) == 0x7f800000u;
        }
    } else {
        const unsigned char *bytes = actions;
        for (Py_ssize_t i = 0; i < count; i++) {
            uint64_t bits;
            memcpy(&bits, bytes + 8 * i, 8);
            found |= (bits & 0x7ff0000000000000ull) == 0x7ff0000000000000ull;
        }
    }
    return found != 0;
}

static int
check_finite(const void *actions, int single, Py_ssize_t B, int m)
{
    if (!any_non_finite(actions, single, B * m)) return 0;
    Py_ssize_t bad[8];
    int count = 0;
    for (Py_ssize_t j = 0; j < B && count < 8; j++)
        for (int i = 0; i < m; i++) {
            double a = single ? (double)((const float *)actions)[j * m + i]
                              : ((const double *)actions)[j * m + i];
            if (!isfinite(a)) {
                bad[count++] = j;
                break;
            }
        }
    if (count == 0) return 0;
    char text[8 * 24 + 2] = "[";
    size_t at = 1;
    for (int i = 0; i < count; i++)
        at += (size_t)snprintf(text + at, sizeof text - at, i ? ", %zd" : "%zd", bad[i]);
    snprintf(text + at, sizeof text - at, "]");
    PyErr_Format(PyExc_ValueError, "actions must be finite; vehicle(s) %s got NaN/inf", text);
    return -1;
}

/* ----- BatchStep: the vector env ---------------------------------------------------------- */
static PyObject *key_time, *key_cost, *key_force, *key_command, *key_height, *key_velocity,
    *key_bump, *key_liftoff;

/* dict[key] = value, taking the reference to value (NULL: an error is set). */
static int
set_item(PyObject *dict, PyObject *key, PyObject *value)
{
    if (value == NULL) return -1;
    int rc = PyDict_SetItem(dict, key, value);
    Py_DECREF(value);
    return rc;
}

typedef struct {
    PyObject_HEAD
    Consts c;
    double *work;           /* (2n + m + 3q) * MAX_BLOCK */
    double **yrow;          /* p row pointers of the outputs */
    PyObject **rows;        /* p arrays of the outputs (episode_step) */
    Py_ssize_t n_steps;     /* episode_step: steps per episode, */
    double dt;              /* step length (s), */
    int stop_on_bump, stop_on_liftoff;
    PyObject *output_keys;  /* and the info key of each output (tuple of str) */
    Helper *helper;         /* the second thread of large batches, or NULL */
} BatchStep;

static void
BatchStep_dealloc(BatchStep *self)
{
    helper_stop(self->helper);
    free_consts(&self->c);
    free(self->work);
    PyMem_Free(self->yrow);
    Py_XDECREF(self->output_keys);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int
BatchStep_init(BatchStep *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"constants", "n_steps", "dt", "stop_on_bump", "stop_on_liftoff",
                             "output_keys", NULL};
    PyObject *constants, *keys = NULL;
    Py_ssize_t n_steps = 0;
    double dt = 0.0;
    int stop_on_bump = 0, stop_on_liftoff = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O|$ndppO", kwlist, &constants, &n_steps, &dt,
                                     &stop_on_bump, &stop_on_liftoff, &keys))
        return -1;
    if (self->c.memory != NULL) {
        PyErr_SetString(PyExc_RuntimeError, "BatchStep is already initialised");
        return -1;
    }
    if (read_consts(constants, &self->c) < 0) return -1;
    if (keys != NULL && (!PyTuple_Check(keys) || PyTuple_GET_SIZE(keys) != self->c.p)) {
        PyErr_Format(PyExc_ValueError, "output_keys must be a tuple of %d str", self->c.p);
        return -1;
    }
    self->work = aligned_malloc(NULL, work_doubles(&self->c) * sizeof(double));
    self->yrow = PyMem_Malloc((size_t)(2 * self->c.p + 1) * sizeof(void *));
    if (self->work == NULL || self->yrow == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    self->n_steps = n_steps;
    self->dt = dt;
    self->stop_on_bump = stop_on_bump;
    self->stop_on_liftoff = stop_on_liftoff;
    self->rows = (PyObject **)(self->yrow + self->c.p);
    self->output_keys = keys == NULL ? NULL : Py_NewRef(keys);
    return 0;
}

static int
get(PyObject *obj, Py_buffer *view, const char *format, Py_ssize_t items, int writable,
    const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (strcmp(view->format, format) != 0 || view->len / view->itemsize != items) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous '%s' buffer of %zd items",
                     name, format, items);
        return -1;
    }
    return 0;
}

/* The actions: a C-contiguous float32/float64 buffer of B * m; single: float32. */
static int
get_actions(const Consts *c, PyObject *obj, Py_buffer *view, int *single, Py_ssize_t *B)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return -1;
    *single = strcmp(view->format, "f") == 0;
    if ((!*single && strcmp(view->format, "d") != 0) || view->len / view->itemsize % c->m) {
        PyBuffer_Release(view);
        PyErr_SetString(PyExc_ValueError, "actions must be float32 or float64 (B, m)");
        return -1;
    }
    *B = view->len / view->itemsize / c->m;
    return 0;
}

/* The job, with the GIL released when it is long enough to matter. Whether any vehicle
 * ended its episode. */
static int
run_step(BatchStep *self, const Job *job)
{
    const Consts *c = job->c;
    if (job->R->S * (c->n + c->p) < 4096) return run_span(job, 0, job->R->S, self->work);
    int any;
    Py_BEGIN_ALLOW_THREADS
    any = run_job(job, self->work, &self->helper, work_doubles(c));
    Py_END_ALLOW_THREADS
    return any;
}

/* step(actions (B, m) f32/f64, X (n, B), U (m, B) out, d (n, B), r (q, B), p (q, B),
 *      y (p, B) out, cost (B) out, flags bool (2, B) out, obs f32 (n, B) out or None).
 * Non-finite actions raise ValueError before anything changes. */
static PyObject *
BatchStep_call(BatchStep *self, PyObject *args, PyObject *kwds)
{
    PyObject *o[10];
    if (kwds != NULL && PyDict_GET_SIZE(kwds) > 0) {
        PyErr_SetString(PyExc_TypeError, "step() takes no keyword arguments");
        return NULL;
    }
    if (!PyArg_ParseTuple(args, "OOOOOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6],
                          &o[7], &o[8], &o[9]))
        return NULL;
    const Consts *c = &self->c;
    Py_buffer v[10];
    int single, held = 0;
    Py_ssize_t B;
    PyObject *result = NULL;
    if (get_actions(c, o[0], &v[0], &single, &B) < 0) return NULL;
    held = 1;
    const char *fmt[9] = {"d", "d", "d", "d", "d", "d", "d", "?", "f"};
    Py_ssize_t items[9] = {c->n * B, c->m * B, c->n * B, c->q * B, c->q * B, c->p * B, B,
                           2 * B, c->n * B};
    const char *names[9] = {"X", "U", "d", "r", "p", "y", "cost", "flags", "obs"};
    int writable[9] = {1, 1, 0, 0, 0, 1, 1, 1, 1};
    int with_obs = o[9] != Py_None;
    for (int i = 1; i < 10 - !with_obs; i++) {
        if (get(o[i], &v[i], fmt[i - 1], items[i - 1], writable[i - 1], names[i - 1]) < 0)
            goto done;
        held = i + 1;
    }
    if (check_finite(v[0].buf, single, B, c->m) < 0) goto done;
    double *y = v[6].buf, **yrow = self->yrow;
    for (int i = 0; i < c->p; i++) yrow[i] = y + i * B;
    char *flags = v[8].buf;
    Rows R = {v[1].buf, v[2].buf, v[3].buf, v[4].buf, v[5].buf, NULL, yrow, v[7].buf, flags,
              flags + B, with_obs ? (float *)v[9].buf : NULL, B, v[0].buf, single};
    Job job = {.c = c, .R = &R};
    run_step(self, &job);
    result = Py_NewRef(Py_None);
done:
    for (int i = 0; i < held; i++) PyBuffer_Release(&v[i]);
    return result;
}

/* The data of a float64 (or bool, or float32) C-contiguous numpy array of `size` items. */
static void *
array_data(PyObject *obj, int type, Py_ssize_t size, int writable, const char *name)
{
    if (!PyArray_Check(obj) || PyArray_TYPE((PyArrayObject *)obj) != type ||
        !PyArray_IS_C_CONTIGUOUS((PyArrayObject *)obj) ||
        PyArray_SIZE((PyArrayObject *)obj) != size ||
        (writable && !PyArray_ISWRITEABLE((PyArrayObject *)obj))) {
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous%s numpy array of %zd %s", name,
                     writable ? " writable" : "", size,
                     type == NPY_DOUBLE ? "float64" : (type == NPY_BOOL ? "bool" : "float32"));
        return NULL;
    }
    return PyArray_DATA((PyArrayObject *)obj);
}

static PyObject *
new_array(int ndim, Py_ssize_t rows, Py_ssize_t cols, int type, void **data)
{
    npy_intp dims[2] = {rows, cols};
    PyObject *a = PyArray_SimpleNew(ndim, dims, type);
    if (a != NULL) *data = PyArray_DATA((PyArrayObject *)a);
    return a;
}

/* episode_step(actions (B, m) f32/f64, k, X (n, B), U (m, B), d (n, B), r (q, B), p (q, B),
 *              r_next (q, B) or None, with_obs)
 *   -> (obs (B, n [+ q]) f32 or None, reward (B), terminated (B), truncated (B), info, done)
 * Step k of every vehicle of the vector env (all at the same step of their episodes):
 * the info dict of the single env with a (B,) or (B, .) array per key, the state
 * observation (the road heights r_next under the contacts with the constants' road_obs)
 * when with_obs, and whether any vehicle's episode ended. X and U are updated. */
static PyObject *
BatchStep_episode_step(BatchStep *self, PyObject *args)
{
    PyObject *o[8];
    Py_ssize_t k;
    int with_obs;
    if (!PyArg_ParseTuple(args, "OnOOOOOOp", &o[0], &k, &o[1], &o[2], &o[3], &o[4], &o[5],
                          &o[6], &with_obs))
        return NULL;
    const Consts *c = &self->c;
    if (self->output_keys == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "episode_step needs BatchStep(..., output_keys=...)");
        return NULL;
    }
    int n = c->n, m = c->m, q = c->q, p = c->p;
    Py_buffer va;
    int single;
    Py_ssize_t B;
    if (get_actions(c, o[0], &va, &single, &B) < 0) return NULL;
    PyObject *made[9] = {NULL};
    PyObject *info = NULL, *obs = Py_None, *result = NULL;
    double *X = array_data(o[1], NPY_DOUBLE, n * B, 1, "X");
    double *U = X == NULL ? NULL : array_data(o[2], NPY_DOUBLE, m * B, 1, "U");
    const double *d = U == NULL ? NULL : array_data(o[3], NPY_DOUBLE, n * B, 0, "d");
    const double *r = d == NULL ? NULL : array_data(o[4], NPY_DOUBLE, q * B, 0, "r");
    const double *pv = r == NULL ? NULL : array_data(o[5], NPY_DOUBLE, q * B, 0, "p");
    const double *r_next = NULL;
    int road_obs = with_obs && c->road_obs;
    if (pv != NULL && road_obs) r_next = array_data(o[6], NPY_DOUBLE, q * B, 0, "r_next");
    if (pv == NULL || (road_obs && r_next == NULL) || check_finite(va.buf, single, B, m) < 0)
        goto done;
    /* The results: time, cost, force, y rows, heights, velocities, flags, reward, and
     * with actuator lag the commands (made[8]). */
    double *time = NULL, *cost = NULL, *force = NULL, *height = NULL, *velocity = NULL;
    double *reward = NULL, *command = NULL;
    char *bump = NULL, *liftoff = NULL, *terminated = NULL, *truncated = NULL;
    float *z = NULL;
    info = PyDict_New();
    if (info == NULL) goto done;
    /* Every array of the results from the aligned policy; on failure (ok = 0, an error
     * set) the rest are not made. */
    PyObject *policy = PyDataMem_SetHandler(aligned_policy);
    if (policy == NULL) goto done;
    int ok = 1;
    void **data[8] = {(void **)&time, (void **)&cost, (void **)&force, (void **)&height,
                      (void **)&velocity, (void **)&bump, (void **)&liftoff, (void **)&reward};
    int ndims[8] = {1, 1, 2, 2, 2, 1, 1, 1}, types[8] = {NPY_DOUBLE, NPY_DOUBLE, NPY_DOUBLE,
        NPY_DOUBLE, NPY_DOUBLE, NPY_BOOL, NPY_BOOL, NPY_DOUBLE};
    Py_ssize_t lead[8] = {B, B, m, q, q, B, B, B}; /* force, heights, velocities: rows; the
                                                      info holds their (B, .) views */
    for (int i = 0; i < 8 && ok; i++)
        ok = (made[i] = new_array(ndims[i], lead[i], ndims[i] == 2 ? B : 0, types[i], data[i])) != NULL;
    if (ok && c->lag) ok = (made[8] = new_array(2, m, B, NPY_DOUBLE, (void **)&command)) != NULL;
    PyObject *term = NULL, *trunc = NULL, *obs_rows = NULL;
    PyObject **rows = self->rows;
    double **yrow = self->yrow;
    for (int i = 0; i < p; i++) rows[i] = NULL;
    ok = ok && (term = new_array(1, B, 0, NPY_BOOL, (void **)&terminated)) != NULL;
    ok = ok && (trunc = new_array(1, B, 0, NPY_BOOL, (void **)&truncated)) != NULL;
    for (int i = 0; i < p && ok; i++)
        ok = (rows[i] = new_array(1, B, 0, NPY_DOUBLE, (void **)&yrow[i])) != NULL;
    if (ok && with_obs)
        ok = (obs_rows = new_array(2, n + (road_obs ? q : 0), B, NPY_FLOAT32, (void **)&z)) != NULL;
    PyObject *previous = PyDataMem_SetHandler(policy); /* back to the caller's policy */
    Py_DECREF(policy);
    Py_XDECREF(previous);
    int bad = !ok || previous == NULL;
    if (bad) {
        for (int i = 0; i < p; i++) Py_XDECREF(rows[i]);
        Py_XDECREF(term);
        Py_XDECREF(trunc);
        Py_XDECREF(obs_rows);
        goto done;
    }
    /* Into the dict in the single env's order (it owns them from here). */
    bad = bad || set_item(info, key_time, Py_NewRef(made[0])) < 0 ||
          set_item(info, key_cost, Py_NewRef(made[1])) < 0 ||
          set_item(info, key_force, PyArray_Transpose((PyArrayObject *)made[2], NULL)) < 0;
    if (c->lag)
        bad = bad ||
              set_item(info, key_command, PyArray_Transpose((PyArrayObject *)made[8], NULL)) < 0;
    for (int i = 0; i < p; i++) {
        if (!bad) bad = set_item(info, PyTuple_GET_ITEM(self->output_keys, i), rows[i]) < 0;
        else Py_XDECREF(rows[i]);
    }
    bad = bad || set_item(info, key_height, PyArray_Transpose((PyArrayObject *)made[3], NULL)) < 0 ||
          set_item(info, key_velocity, PyArray_Transpose((PyArrayObject *)made[4], NULL)) < 0 ||
          set_item(info, key_bump, Py_NewRef(made[5])) < 0 ||
          set_item(info, key_liftoff, Py_NewRef(made[6])) < 0;
    if (bad) {
        Py_DECREF(term);
        Py_DECREF(trunc);
        Py_XDECREF(obs_rows);
        goto done;
    }
    Rows R = {X, U, d, r, pv, r_next, yrow, cost, bump, liftoff, z, B, va.buf, single, force,
              height, velocity, command};
    Job job = {.c = c, .R = &R, .time = time, .reward = reward, .terminated = terminated,
               .truncated = truncated, .t = (double)k * self->dt, .neg_scale = -c->reward_scale,
               .stop_on_bump = self->stop_on_bump, .stop_on_liftoff = self->stop_on_liftoff,
               .ended = k + 1 >= self->n_steps};
    int any_done = run_step(self, &job);
    if (obs_rows != NULL) { /* (B, dim) rows of the vehicles: the transpose, no copy */
        obs = PyArray_Transpose((PyArrayObject *)obs_rows, NULL);
        Py_DECREF(obs_rows);
        if (obs == NULL) {
            Py_DECREF(term);
            Py_DECREF(trunc);
            goto done;
        }
    } else {
        obs = Py_NewRef(Py_None);
    }
    result = Py_BuildValue("(NNNNNN)", obs, Py_NewRef(made[7]), term, trunc, Py_NewRef(info),
                           PyBool_FromLong(any_done));
done:
    PyBuffer_Release(&va);
    for (int i = 0; i < 9; i++) Py_XDECREF(made[i]);
    Py_XDECREF(info);
    return result;
}

static PyMethodDef BatchStep_methods[] = {
    {"episode_step", (PyCFunction)BatchStep_episode_step, METH_VARARGS,
     "episode_step(actions, k, X, U, d, r, p, r_next, with_obs) -> (obs, reward, terminated, "
     "truncated, info, done): the vector env's common step k."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject BatchStepType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "gym_suspension.physics._kernel.BatchStep",
    .tp_doc = "One step of B vehicles of one configuration (compiled).",
    .tp_basicsize = sizeof(BatchStep),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)BatchStep_init,
    .tp_dealloc = (destructor)BatchStep_dealloc,
    .tp_call = (ternaryfunc)BatchStep_call,
    .tp_methods = BatchStep_methods,
};

/* ----- ScalarStep: one vehicle of the single env ------------------------------------------ */
typedef struct {
    PyObject_HEAD
    Consts c;
    double *x, *u, *y, *work; /* state (n), forces (m), outputs (p), work (n + q) */
    Py_ssize_t k, n_steps;
    double dt;
    int stop_on_bump, stop_on_liftoff;
    Py_buffer dist, heights, velocities; /* (T, n), (T, q), (T, q) float64 */
    int buffers;
    PyObject *output_keys;  /* tuple of str: the info key of each output */
    PyObject *observe;      /* None (state observation in C) or a callable */
    PyObject *coerce;       /* Python fallback turning any action into an (m,) float64 array */
    PyObject *reset_needed; /* exception class for stepping past the end */
} ScalarStep;

static void
ScalarStep_dealloc(ScalarStep *self)
{
    if (self->buffers > 0) PyBuffer_Release(&self->dist);
    if (self->buffers > 1) PyBuffer_Release(&self->heights);
    if (self->buffers > 2) PyBuffer_Release(&self->velocities);
    free_consts(&self->c);
    PyMem_Free(self->x);
    Py_XDECREF(self->output_keys);
    Py_XDECREF(self->observe);
    Py_XDECREF(self->coerce);
    Py_XDECREF(self->reset_needed);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int
get_rows(PyObject *obj, Py_buffer *view, Py_ssize_t items, const char *name)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return -1;
    if (strcmp(view->format, "d") != 0 || view->len / 8 < items) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_ValueError, "%s must be C-contiguous float64 of >= %zd items", name,
                     items);
        return -1;
    }
    return 0;
}

static int
ScalarStep_init(ScalarStep *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"constants", "n_steps", "dt", "stop_on_bump", "stop_on_liftoff",
                             "disturbance", "heights", "velocities", "output_keys",
                             "observe", "coerce", "reset_needed", NULL};
    PyObject *constants, *dist, *heights, *velocities, *keys, *observe, *coerce, *reset_needed;
    Py_ssize_t n_steps;
    double dt;
    int stop_on_bump, stop_on_liftoff;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OndppOOOOOOO", kwlist, &constants, &n_steps,
                                     &dt, &stop_on_bump, &stop_on_liftoff, &dist, &heights,
                                     &velocities, &keys, &observe, &coerce, &reset_needed))
        return -1;
    if (self->c.memory != NULL) {
        PyErr_SetString(PyExc_RuntimeError, "ScalarStep is already initialised");
        return -1;
    }
    if (read_consts(constants, &self->c) < 0) return -1;
    const Consts *c = &self->c;
    if (!PyTuple_Check(keys) || PyTuple_GET_SIZE(keys) != c->p) {
        PyErr_Format(PyExc_ValueError, "output_keys must be a tuple of %d str", c->p);
        return -1;
    }
    self->x = PyMem_Calloc((size_t)(2 * c->n + c->m + c->p + c->q), sizeof(double));
    if (self->x == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    self->u = self->x + c->n;
    self->y = self->u + c->m;
    self->work = self->y + c->p;
    self->n_steps = n_steps;
    self->dt = dt;
    self->k = 0;
    self->stop_on_bump = stop_on_bump;
    self->stop_on_liftoff = stop_on_liftoff;
    if (get_rows(dist, &self->dist, n_steps * c->n, "disturbance") < 0) return -1;
    self->buffers = 1;
    if (get_rows(heights, &self->heights, n_steps * c->q, "heights") < 0) return -1;
    self->buffers = 2;
    if (get_rows(velocities, &self->velocities, n_steps * c->q, "velocities") < 0) return -1;
    self->buffers = 3;
    self->output_keys = Py_NewRef(keys);
    self->observe = Py_NewRef(observe);
    self->coerce = Py_NewRef(coerce);
    self->reset_needed = Py_NewRef(reset_needed);
    return 0;
}

static PyObject *
new_vector(const double *values, int size)
{
    npy_intp dims[1] = {size};
    PyObject *a = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
    if (a != NULL) memcpy(PyArray_DATA((PyArrayObject *)a), values, (size_t)size * sizeof(double));
    return a;
}

/* The action as (m,) doubles: fast for a float32/float64 array of m, else the fallback. */
static int
read_action(ScalarStep *self, PyObject *action, double *a)
{
    int m = self->c.m;
    Py_buffer view;
    if (PyObject_CheckBuffer(action) && PyObject_GetBuffer(action, &view, PyBUF_RECORDS_RO) == 0) {
        int f32 = view.format != NULL && strcmp(view.format, "f") == 0;
        int f64 = view.format != NULL && strcmp(view.format, "d") == 0;
        if (view.ndim == 1 && view.shape[0] == m && (f32 || f64) &&
            view.strides[0] == view.itemsize) {
            for (int i = 0; i < m; i++)
                a[i] = f32 ? (double)((float *)view.buf)[i] : ((double *)view.buf)[i];
            PyBuffer_Release(&view);
            return 0;
        }
        PyBuffer_Release(&view);
    }
    PyErr_Clear();
    PyObject *value = PyObject_CallOneArg(self->coerce, action);
    if (value == NULL) return -1;
    if (PyObject_GetBuffer(value, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        Py_DECREF(value);
        return -1;
    }
    memcpy(a, view.buf, (size_t)m * sizeof(double));
    PyBuffer_Release(&view);
    Py_DECREF(value);
    return 0;
}

static PyObject *
ScalarStep_call(ScalarStep *self, PyObject *args, PyObject *kwds)
{
    PyObject *action;
    if (kwds != NULL && PyDict_GET_SIZE(kwds) > 0) {
        PyErr_SetString(PyExc_TypeError, "step() takes no keyword arguments");
        return NULL;
    }
    if (!PyArg_UnpackTuple(args, "step", 1, 1, &action)) return NULL;
    const Consts *c = &self->c;
    double a[64];
    if (c->m > 64) {
        PyErr_SetString(PyExc_ValueError, "at most 64 actuators");
        return NULL;
    }
    if (read_action(self, action, a) < 0) return NULL;
    for (int i = 0; i < c->m; i++)
        if (!isfinite(a[i])) {
            PyErr_SetString(PyExc_ValueError, "action must be finite");
            return NULL;
        }
    Py_ssize_t k = self->k;
    if (k >= self->n_steps) {
        PyErr_SetString(self->reset_needed,
                        "the episode has ended (truncated at the end of the road); call reset()");
        return NULL;
    }
    const double *d = (const double *)self->dist.buf + k * c->n;
    const double *r = (const double *)self->heights.buf + k * c->q;
    const double *pv = (const double *)self->velocities.buf + k * c->q;
    double cost;
    char bump, liftoff;
    double *yrow[c->p > 0 ? c->p : 1];
    for (int i = 0; i < c->p; i++) yrow[i] = self->y + i;
    Rows R = {self->x, self->u, d, r, pv, NULL, yrow, &cost, &bump, &liftoff, NULL, 1, a, 0};
    /* The applied forces: the commands, or with actuator lag the force states at the start
     * of the step (step_one moves the state on). */
    double applied[64];
    if (c->lag) memcpy(applied, self->x + (c->n - c->m), (size_t)c->m * sizeof(double));
    step_one(c, &R, 0, self->work);
    const double *force = c->lag ? applied : self->u;
    PyObject *info = PyDict_New();
    if (info == NULL) return NULL;
    int bad = set_item(info, key_time, PyFloat_FromDouble((double)k * self->dt)) < 0 ||
              set_item(info, key_cost, PyFloat_FromDouble(cost)) < 0 ||
              set_item(info, key_force, c->scalar_info ? PyFloat_FromDouble(force[0])
                                                       : new_vector(force, c->m)) < 0;
    if (c->lag)
        bad = bad || set_item(info, key_command, c->scalar_info ? PyFloat_FromDouble(self->u[0])
                                                               : new_vector(self->u, c->m)) < 0;
    for (int i = 0; i < c->p && !bad; i++)
        bad = set_item(info, PyTuple_GET_ITEM(self->output_keys, i),
                       PyFloat_FromDouble(self->y[i])) < 0;
    bad = bad ||
          set_item(info, key_height,
                   c->scalar_info ? PyFloat_FromDouble(r[0]) : new_vector(r, c->q)) < 0 ||
          set_item(info, key_velocity,
                   c->scalar_info ? PyFloat_FromDouble(pv[0]) : new_vector(pv, c->q)) < 0 ||
          PyDict_SetItem(info, key_bump, bump ? Py_True : Py_False) < 0 ||
          PyDict_SetItem(info, key_liftoff, liftoff ? Py_True : Py_False) < 0;
    if (bad) {
        Py_DECREF(info);
        return NULL;
    }
    self->k = k + 1;
    PyObject *obs;
    if (self->observe == Py_None) {
        npy_intp dims[1] = {c->n + (c->road_obs ? c->q : 0)};
        obs = PyArray_SimpleNew(1, dims, NPY_FLOAT32);
        if (obs != NULL) {
            float *z = PyArray_DATA((PyArrayObject *)obs);
            for (int i = 0; i < c->n; i++) z[i] = scaled(c, self->x[i], i);
            if (c->road_obs) { /* the heights under the contacts at the new step start */
                const double *r_next = (const double *)self->heights.buf + self->k * c->q;
                for (int i = 0; i < c->q; i++) z[c->n + i] = (float)(r_next[i] * c->inv_road_rms);
            }
        }
    } else {
        obs = PyObject_CallNoArgs(self->observe);
    }
    if (obs == NULL) {
        Py_DECREF(info);
        return NULL;
    }
    int terminated = (bump && self->stop_on_bump) || (liftoff && self->stop_on_liftoff);
    PyObject *reward = PyFloat_FromDouble(-c->reward_scale * cost);
    PyObject *result = reward == NULL ? NULL : PyTuple_New(5);
    if (result == NULL) {
        Py_XDECREF(reward);
        Py_DECREF(obs);
        Py_DECREF(info);
        return NULL;
    }
    PyTuple_SET_ITEM(result, 0, obs);
    PyTuple_SET_ITEM(result, 1, reward);
    PyTuple_SET_ITEM(result, 2, Py_NewRef(terminated ? Py_True : Py_False));
    PyTuple_SET_ITEM(result, 3, Py_NewRef(self->k >= self->n_steps ? Py_True : Py_False));
    PyTuple_SET_ITEM(result, 4, info);
    return result;
}

/* get_state() -> (x (n,) array, k, u (m,) array); set_state(x, k, u). */
static PyObject *
ScalarStep_get_state(ScalarStep *self, PyObject *Py_UNUSED(ignored))
{
    PyObject *x = new_vector(self->x, self->c.n);
    PyObject *u = new_vector(self->u, self->c.m);
    if (x == NULL || u == NULL) {
        Py_XDECREF(x);
        Py_XDECREF(u);
        return NULL;
    }
    return Py_BuildValue("(NnN)", x, self->k, u);
}

static PyObject *
ScalarStep_set_state(ScalarStep *self, PyObject *args)
{
    PyObject *x, *u;
    Py_ssize_t k;
    if (!PyArg_ParseTuple(args, "OnO", &x, &k, &u)) return NULL;
    if (k < 0 || k > self->n_steps) {
        PyErr_Format(PyExc_ValueError, "step index must be in [0, %zd], got %zd", self->n_steps, k);
        return NULL;
    }
    Py_buffer vx, vu;
    if (get_rows(x, &vx, self->c.n, "x") < 0) return NULL;
    if (get_rows(u, &vu, self->c.m, "u") < 0) {
        PyBuffer_Release(&vx);
        return NULL;
    }
    memcpy(self->x, vx.buf, (size_t)self->c.n * sizeof(double));
    memcpy(self->u, vu.buf, (size_t)self->c.m * sizeof(double));
    PyBuffer_Release(&vx);
    PyBuffer_Release(&vu);
    self->k = k;
    Py_RETURN_NONE;
}

static PyMethodDef ScalarStep_methods[] = {
    {"get_state", (PyCFunction)ScalarStep_get_state, METH_NOARGS,
     "(x, k, u): SI state, index of the next step, forces of the last step."},
    {"set_state", (PyCFunction)ScalarStep_set_state, METH_VARARGS, "set_state(x, k, u)."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject ScalarStepType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "gym_suspension.physics._kernel.ScalarStep",
    .tp_doc = "One episode's step of a single vehicle (compiled).",
    .tp_basicsize = sizeof(ScalarStep),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)ScalarStep_init,
    .tp_dealloc = (destructor)ScalarStep_dealloc,
    .tp_call = (ternaryfunc)ScalarStep_call,
    .tp_methods = ScalarStep_methods,
};

static PyMethodDef module_methods[] = {
    {"vector_width", vector_width, METH_VARARGS,
     "vector_width([bits]) -> bits of the vectors the blocks of vehicles use (512, 256 or "
     "128); with bits, use those (for tests)."},
    {"threads", threads, METH_VARARGS,
     "threads([count]) -> threads a batch of 1024 or more vehicles may use (1 or 2); with "
     "count, set it."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "gym_suspension.physics._kernel", "Compiled step of any vehicle.", -1, module_methods,
};

PyMODINIT_FUNC
PyInit__kernel(void)
{
    import_array();
    choose_blocks();
    if (PyType_Ready(&ScalarStepType) < 0 || PyType_Ready(&BatchStepType) < 0) return NULL;
    key_time = PyUnicode_InternFromString("time");
    key_cost = PyUnicode_InternFromString("cost");
    key_force = PyUnicode_InternFromString("force");
    key_command = PyUnicode_InternFromString("force_command");
    key_height = PyUnicode_InternFromString("road_height");
    key_velocity = PyUnicode_InternFromString("road_velocity");
    key_bump = PyUnicode_InternFromString("bump_stop");
    key_liftoff = PyUnicode_InternFromString("tire_liftoff");
    if (!key_time || !key_cost || !key_force || !key_command || !key_height || !key_velocity ||
        !key_bump || !key_liftoff)
        return NULL;
    aligned_policy = PyCapsule_New(&aligned_handler, "mem_handler", NULL);
    if (aligned_policy == NULL) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    if (PyModule_AddObjectRef(m, "ScalarStep", (PyObject *)&ScalarStepType) < 0 ||
        PyModule_AddObjectRef(m, "BatchStep", (PyObject *)&BatchStepType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
