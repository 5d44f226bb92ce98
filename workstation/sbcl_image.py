"""Find SBCL and SHOP2, compile SHOP2 once, and build the commands that run it.

SHOP2 is compiled from its source tree the first time it is needed and saved
as an SBCL core under a per-user cache directory (the source tree may be
read-only, as it is in CI). The cache key covers the SBCL version, the SHOP2
sources and our Lisp driver, so a change to any of them rebuilds. Two ways to
start a SHOP2 process are offered:

* ``core``: start SBCL on the saved core (SHOP2 already in memory);
* ``fasl``: start a bare SBCL that loads the compiled SHOP2 files, which is
  what the paper's workstation did for every plan (about 0.4 s a plan).

The user needs nothing but SBCL, cl-iterate and the SHOP2 sources.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from workstation.errors import SetupError

__all__ = [
    "SbclSettings",
    "Shop2Image",
    "find_sbcl",
    "find_shop2_home",
    "default_cache_dir",
    "prepare_image",
    "sbcl_available",
]

LISP_DIR = Path(__file__).resolve().parent / "lisp"
LOADER = LISP_DIR / "load-shop2.lisp"
DRIVER = LISP_DIR / "driver.lisp"
REPO_ROOT = Path(__file__).resolve().parent.parent
ITERATE_DIRS = (
    Path("/usr/share/common-lisp/source/iterate"),
    Path("/usr/share/common-lisp/systems"),
    Path("/usr/local/share/common-lisp/source/iterate"),
)
BUILD_TIMEOUT_S = 600.0


def find_sbcl(explicit: str | None = None) -> str:
    """The SBCL executable: ``explicit``, ``$SBCL``, or ``sbcl`` on PATH."""
    candidate = explicit or os.environ.get("SBCL") or "sbcl"
    found = shutil.which(candidate)
    if not found:
        raise SetupError(
            f"expected the SBCL executable {candidate!r} on PATH, found none "
            "(install it: apt-get install -y sbcl cl-iterate)"
        )
    return found


def find_shop2_home(explicit: str | os.PathLike[str] | None = None) -> Path:
    """The SHOP2 source tree: ``explicit``, ``$SHOP2_HOME``, or the repo's neighbour.

    The default is ``../shared/third_party/shop2`` relative to the repository,
    where this project keeps the reference SHOP2 2.11.
    """
    candidates: list[Path] = []
    if explicit:
        candidates.append(Path(explicit))
    elif os.environ.get("SHOP2_HOME"):
        candidates.append(Path(os.environ["SHOP2_HOME"]))
    else:
        candidates.append(REPO_ROOT.parent / "shared" / "third_party" / "shop2")
    for path in candidates:
        if (path / "shop2.asd").is_file():
            return path.resolve()
    raise SetupError(
        f"expected a SHOP2 source tree holding shop2.asd, found none at {candidates[0]} "
        "(give --shop2-home DIR or set SHOP2_HOME)"
    )


def sbcl_available(shop2_home: str | None = None) -> tuple[bool, str]:
    """Whether the SBCL backends can run here, and if not, why not."""
    try:
        find_sbcl()
        find_shop2_home(shop2_home)
    except SetupError as exc:
        return False, str(exc)
    return True, ""


def default_cache_dir() -> Path:
    """``$WORKSTATION_CACHE``, else ``$XDG_CACHE_HOME/khepera-workstation``."""
    if os.environ.get("WORKSTATION_CACHE"):
        return Path(os.environ["WORKSTATION_CACHE"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "khepera-workstation"


def _iterate_dirs() -> list[Path]:
    return [d for d in ITERATE_DIRS if (d / "iterate.asd").is_file()]


def _sources_digest(sbcl: str, home: Path) -> str:
    digest = hashlib.sha256()
    version = subprocess.run([sbcl, "--version"], capture_output=True, text=True, timeout=30).stdout
    digest.update(version.encode())
    digest.update(str(home).encode())
    for path in sorted(home.rglob("*")):
        sources = path.suffix in (".lisp", ".asd", ".lisp-expr")
        if sources and "examples" not in path.parts and "tests" not in path.parts:
            stat = path.stat()
            digest.update(f"{path.relative_to(home)}:{stat.st_size}:{int(stat.st_mtime)}".encode())
    for path in (LOADER, DRIVER):
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@dataclass(frozen=True)
class SbclSettings:
    """How to start SBCL: memory for deep plans and where things live."""

    sbcl: str | None = None
    shop2_home: str | None = None
    cache_dir: str | None = None
    #: Heap in MB; deep Depots problems need several GB.
    dynamic_space_mb: int = 4096
    #: Control stack; without a big one the deepest plans crash SBCL.
    control_stack: str = "256MB"


@dataclass(frozen=True)
class Shop2Image:
    """A compiled SHOP2 ready to start, and the commands that start it."""

    sbcl: str
    shop2_home: Path
    build_dir: Path
    core: Path
    settings: SbclSettings = field(default_factory=SbclSettings)

    @property
    def fasl_dir(self) -> Path:
        return self.build_dir / "fasl"

    @property
    def domain_fasl_dir(self) -> Path:
        """Where the driver keeps compiled domain files (beside the SHOP2 they were compiled for)."""
        return self.build_dir / "domains"

    def domain_env(self) -> dict[str, str]:
        """Environment of a planning process: where its compiled domain files go (``WS_DOMAIN_FASLS``)."""
        env = dict(os.environ)
        env["WS_DOMAIN_FASLS"] = str(self.domain_fasl_dir) + "/"
        env.pop("WS_SAVE_CORE", None)
        return env

    def loader_env(self) -> dict[str, str]:
        """Environment the Lisp loader reads its folders from (no path is spliced into Lisp)."""
        env = self.domain_env()
        env.update(
            WS_SHOP2_HOME=str(self.shop2_home) + "/",
            WS_FASL_CACHE=str(self.fasl_dir) + "/",
            WS_EXTRA_SYSTEMS=":".join(str(d) + "/" for d in _iterate_dirs()),
            WS_DRIVER=str(DRIVER),
        )
        env.pop("WS_SAVE_CORE", None)
        return env

    def _runtime(self, core: bool) -> list[str]:
        args = [self.sbcl]
        if core:
            args += ["--core", str(self.core)]
        return args + [
            "--dynamic-space-size", str(self.settings.dynamic_space_mb),
            "--control-stack-size", self.settings.control_stack,
            "--noinform", "--disable-ldb", "--lose-on-corruption", "--end-runtime-options",
            "--no-sysinit", "--no-userinit", "--disable-debugger", "--non-interactive",
        ]  # fmt: skip

    def run_once_command(self, domain: Path, problem: Path, name: str, mode: str = "core") -> list[str]:
        """argv that plans ``name`` from the two files and exits (the paper's fork)."""
        if mode == "core":
            head = self._runtime(core=True)
        elif mode == "fasl":
            head = self._runtime(core=False) + ["--load", str(LOADER)]
        else:
            raise SetupError(f"expected SBCL image mode 'core' or 'fasl', found {mode!r}")
        return head + ["--eval", "(workstation-driver:run-once)", "--end-toplevel-options",
                       str(domain), str(problem), name]

    def serve_command(self) -> list[str]:
        """argv of a warm SHOP2 process that reads requests on its stdin."""
        return self._runtime(core=True) + ["--eval", "(workstation-driver:serve)", "--end-toplevel-options"]


def prepare_image(settings: SbclSettings = SbclSettings()) -> Shop2Image:
    """Find SBCL and SHOP2 and build the cached core if it is not built yet.

    Safe to call from several processes at once: builds are serialised by a
    lock file and the core appears under its final name only when complete.
    """
    sbcl = find_sbcl(settings.sbcl)
    home = find_shop2_home(settings.shop2_home)
    if not _iterate_dirs():
        raise SetupError(
            "expected cl-iterate's iterate.asd under /usr/share/common-lisp, found none "
            "(install it: apt-get install -y cl-iterate)"
        )
    cache = Path(settings.cache_dir) if settings.cache_dir else default_cache_dir()
    build_dir = cache / f"shop2-{_sources_digest(sbcl, home)}"
    image = Shop2Image(sbcl=sbcl, shop2_home=home, build_dir=build_dir, core=build_dir / "shop2.core",
                       settings=settings)
    if image.core.is_file():
        return image
    build_dir.mkdir(parents=True, exist_ok=True)
    with open(cache / f"{build_dir.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not image.core.is_file():
                _build(image)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return image


def _build(image: Shop2Image) -> None:
    partial = image.build_dir / f"shop2.core.{os.getpid()}.partial"
    env = image.loader_env()
    env["WS_SAVE_CORE"] = str(partial)
    command = [
        image.sbcl, "--dynamic-space-size", str(image.settings.dynamic_space_mb), "--noinform",
        "--disable-ldb", "--end-runtime-options", "--no-sysinit", "--no-userinit",
        "--disable-debugger", "--non-interactive", "--load", str(LOADER),
    ]  # fmt: skip
    try:
        result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        partial.unlink(missing_ok=True)
        raise SetupError(f"expected SHOP2 to compile within {BUILD_TIMEOUT_S:.0f} s, found it still running") from exc
    if result.returncode != 0 or not partial.is_file():
        partial.unlink(missing_ok=True)
        tail = (result.stderr or result.stdout)[-2000:]
        raise SetupError(f"expected SHOP2 from {image.shop2_home} to compile and load,"
                         f" found exit {result.returncode}:\n{tail}")
    os.replace(partial, image.core)
