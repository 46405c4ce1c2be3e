"""Build hooks only (the project's metadata is in pyproject.toml): install
``forcetrack-gymnasium-plugin.pth`` into site-packages, for a wheel (``pip install .``) and for
the editable install (``pip install -e .``, what ``make`` does), so that ``import gymnasium``
registers the envs (``_forcetrack_gymnasium_plugin``). Installers list the file in the
installation's RECORD, so ``pip uninstall forcetrack`` removes it.
"""

from __future__ import annotations

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.editable_wheel import editable_wheel

# Sorts after setuptools' `__editable__.forcetrack-*.pth`, whose finder must be in place first
# for an editable install to import the module (site reads .pth files in name order).
PTH_NAME = "forcetrack-gymnasium-plugin.pth"
# Guarded: an editable install whose source tree was moved or deleted must not make every
# interpreter start print site's "Error processing line 1" traceback.
PTH_LINE = (
    "import importlib.util as _u; _u.find_spec('_forcetrack_gymnasium_plugin') is not None"
    " and __import__('_forcetrack_gymnasium_plugin').install()\n"
)


def write_pth(directory: str | Path) -> str:
    """Write the ``.pth`` file into ``directory`` (a wheel's root is site-packages)."""
    path = Path(directory, PTH_NAME)
    path.write_text(PTH_LINE, encoding="ascii")
    return str(path)


class BuildPyWithPth(build_py):
    """A wheel: the ``.pth`` beside the packages in ``build_lib`` (the wheel's root)."""

    def run(self) -> None:
        super().run()
        if not self.editable_mode:
            write_pth(self.build_lib)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = list(super().get_outputs(include_bytecode))
        if not self.editable_mode:
            outputs.append(str(Path(self.build_lib, PTH_NAME)))
        return outputs


class EditableWheelWithPth(editable_wheel):
    """The editable wheel: setuptools zips ``installation_dir`` (the unpacked wheel) after this
    hook, so the ``.pth`` lands in site-packages with a correct RECORD. ``_install_namespaces``
    is setuptools' private hook for exactly such files (legacy namespace ``.pth`` files);
    tests/test_gymnasium_plugin.py builds an editable wheel and fails if the file is missing."""

    def _install_namespaces(self, installation_dir: str, pth_prefix: str) -> None:
        super()._install_namespaces(installation_dir, pth_prefix)
        write_pth(installation_dir)


setup(cmdclass={"build_py": BuildPyWithPth, "editable_wheel": EditableWheelWithPth})
