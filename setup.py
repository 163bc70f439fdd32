"""The optional compiled step; everything else about the project is in pyproject.toml.

setuptools' ``[tool.setuptools.ext-modules]`` table is still experimental and warns at
every build, so the extension is declared here. ``optional=True``: without a compiler
(or numpy's headers) the install still succeeds and the envs use the numpy reference
step it is tested against.
"""

from setuptools import Extension, setup


def numpy_include() -> list[str]:
    try:
        import numpy
    except ImportError:  # the build then fails for this optional extension only
        return []
    return [numpy.get_include()]


setup(
    ext_modules=[
        Extension(
            "gym_suspension.physics._kernel",
            sources=["gym_suspension/physics/_kernel.c"],
            include_dirs=numpy_include(),
            optional=True,
        ),
    ]
)
