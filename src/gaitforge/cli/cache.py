"""``gaitforge cache info|clear``: what the per-user cache holds, and emptying it."""

from __future__ import annotations

import argparse

from ..cache import KNOWN_KINDS, CacheInfo
from ..errors import GaitforgeError, InputError
from ._common import CACHE_HELP, add_output_flags, cache_from_args, emit


def _size(n: int) -> str:
    """``n`` bytes in the largest unit that keeps the number at least 1 (powers of 1024).

    >>> _size(0), _size(1536), _size(5 * 1024**3)
    ('0 B', '1.5 KiB', '5.0 GiB')
    """
    value, unit = float(n), "B"
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if value < 1024 or unit == "TiB":
            break
        value /= 1024
    return f"{n} B" if unit == "B" else f"{value:.1f} {unit}"


def _payload(info: CacheInfo) -> dict:
    def usage(u):
        return {"entries": u.entries, "bytes": u.size_bytes}

    return {"root": str(info.root), "enabled": info.enabled,
            "kinds": {kind: usage(u) for kind, u in info.kinds.items()}, "total": usage(info.total)}


def _render_info(p: dict) -> str:
    width = max(12, *(len(k) + 2 for k in p["kinds"]))
    lines = [f"cache root: {p['root']}" + ("" if p["enabled"] else "  (not used: --no-cache)"),
             f"{'kind':<{width}}{'entries':>8}  size"]
    for kind, u in [*p["kinds"].items(), ("total", p["total"])]:
        lines.append(f"{kind:<{width}}{u['entries']:>8}  {_size(u['bytes'])}")
    return "\n".join(lines)


def _info(args: argparse.Namespace) -> int:
    emit(_payload(cache_from_args(args).info()), args.json, _render_info)
    return 0


def _clear(args: argparse.Namespace) -> int:
    cache = cache_from_args(args)
    if args.kind is not None:
        kinds = sorted(set(KNOWN_KINDS) | set(cache.info().kinds))
        if args.kind not in kinds:
            raise InputError(f"--kind {args.kind!r}: not a cache kind (kinds: {', '.join(kinds)})")
    try:
        removed = cache.clear(args.kind)
    except OSError as exc:
        raise GaitforgeError(f"cannot clear the cache: {exc.filename}: {exc.strerror or exc}") from None
    payload = {"root": str(cache.root), "kind": args.kind, "removed": removed}
    what = "entries" if args.kind is None else f"{args.kind} entries"
    emit(payload, args.json, lambda p: f"removed {p['removed']} {what} from {p['root']}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("cache", help="the per-user cache of built solvers and solved gaits: info, clear",
                              epilog=CACHE_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = p.add_subparsers(dest="cache_action", metavar="ACTION", required=True)
    sp = actions.add_parser("info", help="the cache folder, and the entries and size of each kind")
    add_output_flags(sp)
    sp.set_defaults(func=_info)
    sp = actions.add_parser("clear", help="delete the cache's entries (all, or one kind)")
    sp.add_argument("--kind", metavar="K", help=f"only this kind ({', '.join(KNOWN_KINDS)}, or another on disk)")
    add_output_flags(sp)
    sp.set_defaults(func=_clear)
