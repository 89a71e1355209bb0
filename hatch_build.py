"""Hatchling build hook: compiles Layer 1's C kernel (agent/zenfleet_agent/paper_layers/
_l1_kernel.c) with the building interpreter's own compiler settings (sysconfig's CC, CCSHARED,
LDSHARED, include dir and EXT_SUFFIX).

- Editable install (``pip install -e .``, what the Makefile does): the extension is written next
  to its source, where the editable path finds it (it is .gitignored).
- Wheel: the extension is compiled into a temporary directory and force-included; the wheel is
  then tagged for this interpreter and platform.

The flags keep the IEEE operations as written (``-O2 -ffp-contract=off``, no fused
multiply-add, never ``-ffast-math``; sin/cos/hypot are libm's, as Python's), so the kernel is
bit-identical to the pure-Python reference. When compiling fails (no compiler, no headers, an
unverified Python), the build prints one warning line and succeeds: the package then runs the
pure-Python path. ``ZENFLEET_BUILD_KERNEL=0`` skips the kernel.

``python hatch_build.py`` (re)builds the extension in place, without pip.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent
SOURCE = ROOT / "agent" / "zenfleet_agent" / "paper_layers" / "_l1_kernel.c"
MODULE_DIR = "zenfleet_agent/paper_layers"  # in the wheel
FLAGS = [
    "-O2",
    "-ffp-contract=off",
    "-fno-fast-math",
    # Each call stays libm's own (no sincos fusion), as math.sin/math.cos call them.
    "-fno-builtin-sin",
    "-fno-builtin-cos",
    "-fno-builtin-sincos",
    "-fno-builtin-hypot",
]


def source_digest() -> str:
    """SHA-256 of the C source; the module carries it so a test can tell a stale build."""
    return hashlib.sha256(SOURCE.read_bytes()).hexdigest()


def extension_name() -> str:
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    return "_l1_kernel" + suffix


def compile_kernel(out_dir: Path) -> Path:
    """Compile and link the kernel into ``out_dir``; raises on any failure."""
    cfg = sysconfig.get_config_var
    cc = shlex.split(os.environ.get("CC") or cfg("CC") or "cc")
    ccshared = shlex.split(cfg("CCSHARED") or "-fPIC")
    ldshared = shlex.split(os.environ.get("LDSHARED") or cfg("LDSHARED") or f"{cc[0]} -shared")
    include = sysconfig.get_paths()["include"]
    target = out_dir / extension_name()
    with tempfile.TemporaryDirectory(prefix="zenfleet-kernel-") as tmp:
        obj = Path(tmp) / "_l1_kernel.o"
        digest = f'-DKERNEL_SOURCE_SHA256="{source_digest()}"'
        compile_cmd = [*cc, *ccshared, *FLAGS, digest, f"-I{include}", "-c", str(SOURCE)]
        subprocess.run([*compile_cmd, "-o", str(obj)], check=True, capture_output=True, text=True)
        built = Path(tmp) / target.name
        subprocess.run(
            [*ldshared, str(obj), "-o", str(built)], check=True, capture_output=True, text=True
        )
        out_dir.mkdir(parents=True, exist_ok=True)
        os.replace(built, target)
    return target


def failure_reason(error: BaseException) -> str:
    if isinstance(error, subprocess.CalledProcessError):
        lines = [line for line in (error.stderr or "").splitlines() if "error" in line]
        detail = lines[0].strip() if lines else f"exit status {error.returncode}"
        return f"{Path(str(error.cmd[0])).name}: {detail}"
    return f"{type(error).__name__}: {error}"


WARNING = "zenfleet: the compiled L1 kernel was not built ({}); the pure-Python path is used"


try:
    from hatchling.builders.hooks.plugin.interface import BuildHookInterface
except ImportError:  # python hatch_build.py without hatchling
    BuildHookInterface = object


class KernelBuildHook(BuildHookInterface):  # type: ignore[misc,valid-type]
    """Builds the kernel for the wheel target (standard and editable)."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if os.environ.get("ZENFLEET_BUILD_KERNEL", "1") == "0":
            self.app.display_warning(WARNING.format("ZENFLEET_BUILD_KERNEL=0"))
            return
        editable = version == "editable"
        self._tmp: str | None = None if editable else tempfile.mkdtemp(prefix="zenfleet-wheel-")
        out_dir = SOURCE.parent if self._tmp is None else Path(self._tmp)
        try:
            built = compile_kernel(out_dir)
        except (OSError, subprocess.SubprocessError) as error:
            if editable:  # an extension left from an older source must not shadow the reference
                (out_dir / extension_name()).unlink(missing_ok=True)
            self.app.display_warning(WARNING.format(failure_reason(error)))
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        if not editable:
            build_data["force_include"][str(built)] = f"{MODULE_DIR}/{built.name}"

    def finalize(self, version: str, build_data: dict[str, Any], artifact_path: str) -> None:
        if getattr(self, "_tmp", None) is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)


def main() -> int:
    try:
        built = compile_kernel(SOURCE.parent)
    except (OSError, subprocess.SubprocessError) as error:
        print("warning: " + WARNING.format(failure_reason(error)), file=sys.stderr)
        return 1
    print(f"built {built.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
