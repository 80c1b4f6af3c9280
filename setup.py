"""setuptools' build, with the Zoo configs shipped inside the package.

``zoo_configs/`` at the top of the repository is the configs' source (where the RL Zoo keeps its ``hyperparams/``);
the build copies its files into the package as ``sb3_mets/zoo_configs/`` (``build_py``, setuptools' extension point
for what a build puts in a package), so that an installed sb3_mets finds them
(``sb3_mets.runs.files.zoo_config_folder``). The sdist carries the folder itself (MANIFEST.in). Everything else is
in setup.cfg.
"""

import glob
import os

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyWithZooConfigs(build_py):
    """``build_py``, then ``zoo_configs/*`` copied to ``sb3_mets/zoo_configs/`` in the build."""

    def run(self) -> None:
        super().run()
        target = os.path.join(self.build_lib, "sb3_mets", "zoo_configs")
        self.mkpath(target)
        for path in sorted(glob.glob(os.path.join("zoo_configs", "*.yml"))) + [os.path.join("zoo_configs", "README.md")]:
            self.copy_file(path, os.path.join(target, os.path.basename(path)))


setup(cmdclass={"build_py": BuildPyWithZooConfigs})
