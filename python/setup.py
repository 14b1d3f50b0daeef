"""pip install keepout without the network (docs/PYTHON.md, docs/INSTALL.md),
from the checkout or from a build, or a wheel of it:

    /usr/bin/python3 -m venv --system-site-packages ENV
    ENV/bin/pip install --no-build-isolation --no-index ./python          # builds (cmake) if need be
    ENV/bin/pip install --no-build-isolation --no-index build/release/python
    ENV/bin/pip wheel --no-build-isolation --no-index --no-deps -w dist build/release/python

CMake copies this file beside the built package (build/release/python/)."""

import os
import pathlib
import re
import subprocess

from setuptools import setup
from setuptools.dist import Distribution


class BinaryDistribution(Distribution):
    def has_ext_modules(self):  # the package holds a compiled module
        return True


here = pathlib.Path(__file__).resolve().parent
package = here / "keepout"
if not any(package.glob("_keepout*.so")):
    # the checkout's python/: build the module with the release preset, and take the built package
    root = here.parent
    if not (root / "CMakePresets.json").exists():
        raise SystemExit(f"{package} has no _keepout module and {root} is not a keepout checkout")
    subprocess.run(["cmake", "--preset", "release"], cwd=root, check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", "--preset", "release", "--target", "keepout_python"], cwd=root, check=True,
                   stdout=subprocess.DEVNULL)
    package = root / "build" / "release" / "python" / "keepout"

# the version CMake wrote from the project's (keepout --version prints the same)
version = re.search(r'__version__ = "([^"]+)"', (package / "_version.py").read_text()).group(1)

setup(
    name="keepout",
    version=version,
    description="The adversarial robot game Keepout as a PettingZoo-style environment, and GraWoLF",
    packages=["keepout", "keepout.deep"],
    package_dir={"keepout": os.path.relpath(package, here), "keepout.deep": os.path.relpath(package / "deep", here)},
    package_data={"keepout": ["_keepout*.so", "configs/*.toml"]},
    distclass=BinaryDistribution,
    python_requires=">=3.9",
    install_requires=["numpy"],
    zip_safe=False,
)
