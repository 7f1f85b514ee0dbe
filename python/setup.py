# The wheel holds the pybind11 module CMake built (reachcast/_reachcast*.so), so it is a
# platform wheel (cp3X-cp3X-linux_x86_64), not a pure-Python one; the metadata is
# pyproject.toml's.
from setuptools import setup
from setuptools.dist import Distribution


class BinaryDistribution(Distribution):
    def has_ext_modules(self):
        return True


setup(distclass=BinaryDistribution)
