"""Everything is declared in pyproject.toml; this file only puts ``skillweave-gymnasium.pth`` into site-packages.

Gymnasium >= 1.0 no longer loads plugin entry points; the .pth arms ``_skillweave_gymnasium_hook``, which
registers the ``skillweave/<Name>-v0`` ids when Gymnasium is imported. A .pth is only read from a site
directory, so it must sit at the root of the wheel (purelib), outside every package: ``build_py`` copies it
there for ``pip install .``, and ``editable_wheel`` adds it to the wheel of ``pip install -e .`` (which never
packs build_py's output). Being listed in the wheel's RECORD, ``pip uninstall`` removes it.
"""

from __future__ import annotations

import base64
import hashlib
import os
import zipfile
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.editable_wheel import editable_wheel

PTH = Path("src", "skillweave-gymnasium.pth")


class BuildPyWithPth(build_py):
    def run(self) -> None:
        super().run()
        if not self.editable_mode:
            self.copy_file(str(PTH), os.path.join(self.build_lib, PTH.name), preserve_mode=False)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = super().get_outputs(include_bytecode)
        return outputs if self.editable_mode else [*outputs, os.path.join(self.build_lib, PTH.name)]


class EditableWheelWithPth(editable_wheel):
    def run(self) -> None:
        super().run()
        name = self.distribution.get_name().replace("-", "_")
        wheels = sorted(Path(self.dist_dir).glob(f"{name}-*.editable-*.whl"), key=os.path.getmtime)
        if not wheels:
            raise RuntimeError(f"no editable wheel for {name} in {self.dist_dir}")
        add_to_wheel(wheels[-1], PTH.name, PTH.read_bytes())


def add_to_wheel(wheel: Path, arcname: str, data: bytes) -> None:
    """Rewrite ``wheel`` with ``arcname`` added at its root and listed in its RECORD."""
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    row = f"{arcname},sha256={digest},{len(data)}\n".encode()
    tmp = wheel.with_suffix(".tmp")
    with zipfile.ZipFile(wheel) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        records = [i for i in src.infolist() if i.filename.endswith(".dist-info/RECORD")]
        if len(records) != 1:
            raise RuntimeError(f"{wheel}: expected one RECORD, found {len(records)}")
        for item in src.infolist():
            payload = src.read(item.filename)
            if item is records[0]:
                payload = row + payload
            dst.writestr(item, payload)
        dst.writestr(arcname, data)
    tmp.replace(wheel)


setup(cmdclass={"build_py": BuildPyWithPth, "editable_wheel": EditableWheelWithPth})
