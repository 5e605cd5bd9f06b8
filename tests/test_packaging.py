"""The distribution installs one top-level package, `legvision`, which imports from outside the repository."""
from __future__ import annotations

import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _source_copy(tmp_path: Path) -> Path:
    """The tracked files only (a fresh clone's view), so no build/ or .venv leaks into the wheel."""
    src = tmp_path / "src"
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for name in files:
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            (src / name).write_bytes((ROOT / name).read_bytes())
    return src


def test_wheel_holds_only_the_legvision_namespace_and_imports_from_outside(tmp_path):
    src = _source_copy(tmp_path)
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--quiet",
                    "--disable-pip-version-check", "-w", str(wheels), str(src)], check=True, capture_output=True)
    (wheel,) = wheels.glob("legvision-*.whl")
    dist_info = "-".join(wheel.name.split("-")[:2]) + ".dist-info"
    top = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert top == {"legvision", dist_info}, top
    names = zipfile.ZipFile(wheel).namelist()
    assert "legvision/models/config.py" in names and "legvision/cli/main.py" in names
    assert "legvision/analysis/calibration/bundle.py" in names

    target = tmp_path / "target"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--disable-pip-version-check",
                    "--target", str(target), str(wheel)], check=True, capture_output=True)
    assert {p.name for p in target.iterdir()} - {"bin"} == {"legvision", dist_info}  # bin/: the console script
    # -S: no site-packages .pth files, so the editable install of this checkout is not on the path.
    code = (f"import sys; sys.path[:0] = [{str(target)!r}, {sysconfig.get_paths()['purelib']!r}, "
            f"{sysconfig.get_paths()['platlib']!r}]; import legvision.models, legvision.cli.main; "
            "from legvision.models.config import load_config; load_config(); print(legvision.models.__path__[0])")
    out = subprocess.run([sys.executable, "-S", "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().startswith(str(target))
