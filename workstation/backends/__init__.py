"""Planner backends, chosen by name with :func:`make_backend`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from workstation.backends.base import Backend, PlanJob, PlanOutcome
from workstation.config import WorkstationConfig
from workstation.sbcl_image import SbclSettings

__all__ = ["Backend", "PlanJob", "PlanOutcome", "make_backend"]


def make_backend(config: WorkstationConfig, preload: Sequence[Path] = ()) -> Backend:
    """The backend ``config.planner`` names, configured from ``config``.

    With ``config.strict_domains`` every file of ``preload`` is first read by
    our planner with its static checks as errors, whichever backend plans:
    :class:`SetupError` names the first finding.
    """
    if config.strict_domains:
        from workstation.registry import check_strictly

        check_strictly(preload, config.lisp_files)
    settings = SbclSettings(sbcl=config.sbcl, shop2_home=config.shop2_home, cache_dir=config.cache_dir,
                            dynamic_space_mb=config.dynamic_space_mb, control_stack=config.control_stack)
    cap = config.max_planner_output_bytes
    if config.planner == "embedded":
        from workstation.backends.embedded import EmbeddedBackend

        return EmbeddedBackend(config.concurrency, preload=preload, max_output_bytes=cap,
                               inline_budget_s=config.inline_budget_ms / 1000.0, lisp_files=config.lisp_files,
                               strict=config.strict_domains)
    if config.planner == "fork":
        from workstation.backends.fork import DEFAULT_SHOP_COMMAND, ForkBackend

        command = config.fork_command or DEFAULT_SHOP_COMMAND + (("--strict",) if config.strict_domains else ())
        return ForkBackend(config.concurrency or 2, command, max_output_bytes=cap)
    if config.planner == "sbcl":
        from workstation.backends.sbcl_fork import SbclForkBackend

        return SbclForkBackend(config.concurrency or 2, settings, mode=config.sbcl_mode)
    from workstation.backends.sbcl_pool import SbclPoolBackend

    return SbclPoolBackend(config.concurrency or 2, settings, max_output_bytes=cap, preload=preload)
