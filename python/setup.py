"""Builds otoc._otoc with the project's CMake: the tree above this folder,
configured for the extension alone (no server, no tests) in the build's
temporary folder; or takes a module the project's own build already made
(OTOC_EXTENSION=path/to/_otoc*.so, as `make python` and the tests do).

CMAKE_BUILD_PARALLEL_LEVEL sets the compile jobs (default: every core) and
CMAKE_CXX_COMPILER_LAUNCHER=ccache, if set, caches the compiles."""

import glob
import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent.parent


class CMakeExtension(Extension):
    def __init__(self, name: str) -> None:
        super().__init__(name, sources=[])


class CMakeBuild(build_ext):
    def build_extension(self, ext: Extension) -> None:
        target = Path(self.get_ext_fullpath(ext.name)).resolve()
        target.parent.mkdir(parents=True, exist_ok=True)
        prebuilt = os.environ.get("OTOC_EXTENSION")
        if prebuilt:
            shutil.copy2(prebuilt, target)
            return
        if not (ROOT / "core" / "CMakeLists.txt").exists():
            sys.exit(
                f"otoc: the project's sources are not at {ROOT} (the package builds from "
                "python/ inside the otoc repository), and OTOC_EXTENSION names no built module"
            )
        build_dir = Path(self.build_temp).resolve() / "cmake"
        configure = [
            "cmake", "-S", str(ROOT), "-B", str(build_dir),
            "-DCMAKE_BUILD_TYPE=Release",
            "-DOTOC_BUILD_TESTS=OFF",
            "-DOTOC_BUILD_SERVER=OFF",
            "-DOTOC_BUILD_PYTHON=ON",
            f"-DPython_EXECUTABLE={sys.executable}",
        ]
        try:  # pybind11 from a package index (an isolated build) has its CMake files inside
            import pybind11

            if Path(pybind11.get_cmake_dir()).is_dir():
                configure.append(f"-Dpybind11_DIR={pybind11.get_cmake_dir()}")
        except ImportError:
            pass
        jobs = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL", str(os.cpu_count() or 1))
        subprocess.run(configure, check=True)
        subprocess.run(
            ["cmake", "--build", str(build_dir), "--target", "otoc_python", "-j", jobs], check=True
        )
        built = glob.glob(str(build_dir / "python" / "_otoc*.so"))
        if len(built) != 1:
            sys.exit(f"otoc: expected one _otoc*.so in {build_dir / 'python'}, found {built}")
        shutil.copy2(built[0], target)


setup(ext_modules=[CMakeExtension("otoc._otoc")], cmdclass={"build_ext": CMakeBuild})
