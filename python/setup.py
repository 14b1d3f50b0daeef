"""pip install from a build, without the network (docs/PYTHON.md):

    /usr/bin/python3 -m venv --system-site-packages ENV
    ENV/bin/pip install --no-build-isolation --no-index build/release/python

CMake copies this file beside the built package (build/release/python/keepout/)."""

import pathlib

from setuptools import setup
from setuptools.dist import Distribution


class BinaryDistribution(Distribution):
    def has_ext_modules(self):  # the package holds a compiled module
        return True


here = pathlib.Path(__file__).resolve().parent
if not any((here / "keepout").glob("_keepout*.so")):
    raise SystemExit(f"{here}/keepout has no _keepout module: build first (cmake --build --preset release), "
                     "then install from build/release/python")

setup(
    name="keepout",
    version="0.1.0",
    description="The adversarial robot game Keepout as a PettingZoo-style environment, and GraWoLF",
    packages=["keepout"],
    package_data={"keepout": ["_keepout*.so"]},
    distclass=BinaryDistribution,
    python_requires=">=3.9",
    install_requires=["numpy"],
    zip_safe=False,
)
