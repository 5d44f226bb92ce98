"""SHOP2's task-network bookkeeping, as pure functions over nested tuples.

The planner keeps two views of the pending work, exactly as SHOP2 does: the
network (``:ordered``/``:unordered`` nesting) and the list of *top tasks* (those
with no pending predecessor).  SHOP2 finds tasks in both by structural equality,
so two equal tasks are interchangeable; we follow the same rules so that the
same task is chosen and the same successors become ready.
"""

from __future__ import annotations

from typing import Any, Final, NamedTuple

from .errors import PlanningError
from .model import IMMEDIATE, INOP, ORDERED, TASK, UNORDERED
from .terms import Atom, Term, format_term

__all__ = [
    "get_top_tasks",
    "remove_first",
    "replace_task_top_list",
    "replace_task_main_list",
    "delete_task_top_list",
    "force_immediate_reduction",
    "get_immediate",
    "task_name",
    "task_body",
    "all_tasks",
    "Net",
    "Leads",
    "replace_in_root",
    "delete_in_root",
    "net_depth",
]

Net = Any
"""A task network: a task ``(:task [:immediate] name arg...)`` or ``(:ordered net...)`` /
``(:unordered net...)``; nested tuples, read structurally throughout this module."""


def task_name(task: Atom) -> Term:
    return task[2] if task[1] == IMMEDIATE else task[1]


def task_body(task: Atom) -> Atom:
    return task[2:] if task[1] == IMMEDIATE else task[1:]


def get_top_tasks(net: Net) -> list[Atom]:
    if net == () or net is None:
        return []
    kind = net[0]
    if kind == UNORDERED:
        out: list[Atom] = []
        for sub in net[1:]:
            out.extend(get_top_tasks(sub))
        return out
    if kind == ORDERED:
        return get_top_tasks(net[1]) if len(net) > 1 else []
    if kind == TASK:
        return [net]
    raise PlanningError(f"expected a task network (:ordered, :unordered or a task), found {format_term(net)}")


def remove_first(lst: list[Atom], item: Atom) -> list[Atom]:
    try:
        i = lst.index(item)  # the first x equal to ITEM
    except ValueError:
        return list(lst)
    return lst[:i] + lst[i + 1:]


def replace_task_top_list(top: list[Atom], task: Atom, reduction: Net) -> list[Atom]:
    return remove_first(top, task) + get_top_tasks(reduction)


def _wrap(container: Net, root: bool) -> Net:
    """A container with one child is the child (except at the root).

    SHOP2 keeps such wrappers, and a recursive method then nests them one level
    deeper per step; the task-network rules treat ``(:ordered X)`` and
    ``(:unordered X)`` exactly like ``X``, so dropping them keeps the same
    choices while the network stays shallow.
    """
    if not root and len(container) == 2:
        return container[1]
    return container


def _ordered_miss(net: Net, task: Atom) -> bool:
    """Whether replacing TASK in the ``:ordered`` NET certainly finds nothing.

    Only the first element of an ``:ordered`` network can be replaced, so a
    chain of ``:ordered`` firsts ending in a task other than TASK (the usual
    case in a wide ``:unordered`` network) is skipped without being rebuilt.
    """
    while net[0] == ORDERED:
        if len(net) < 2:
            return True
        net = net[1]
        if not net:
            return True
    return bool(net[0] == TASK and net != task)


_WIDE: Final = 8
"""An ``:unordered`` root network of more elements than this is searched through its leads (see :class:`Leads`)."""


class Leads(NamedTuple):
    """What replacing and deleting need to know of a wide ``:unordered`` root network.

    Replacing a task in a 60-wide network happens at every reduction; with
    the leads, finding the first element that holds the task is one
    ``tuple.index`` (a task compares unequal to None and False), then only
    the complex elements before it are searched.  A search node keeps its
    network's leads beside the network, and a child's are its parent's with
    the one changed element's lead put in: nothing is kept anywhere else,
    so nothing outlives the nodes.
    """

    leads: tuple[Any, ...]
    """Per element: its one reachable task (see :func:`_lead`), False if none, None if complex."""
    complex: tuple[int, ...]
    """The positions of the complex elements, in order."""


def _lead(sub: Net) -> Any:
    """The one task of SUB that replacing can reach, False if none, None if that takes a search.

    A task is its own lead; an ``:ordered`` chain of firsts ending in a task
    leads with that task (only the first element of an ``:ordered`` network
    can be replaced); a chain ending in an ``:unordered`` network, or
    anything else, is *complex* and is searched as before.
    """
    if type(sub) is not tuple or not sub:
        return None
    kind = sub[0]
    if kind == TASK:
        return sub
    if kind != ORDERED:
        return None
    while sub[0] == ORDERED:
        if len(sub) < 2:
            return False
        sub = sub[1]
        if type(sub) is not tuple:
            return None
        if not sub:
            return False
    return sub if sub[0] == TASK else None


def _leads(net: Net, known: Leads | None) -> Leads:
    if known is not None:
        return known
    leads = tuple([_lead(sub) for sub in net[1:]])
    return Leads(leads, tuple([i for i, x in enumerate(leads) if x is None]))


def _is_wide(net: Net) -> bool:
    return type(net) is tuple and len(net) > _WIDE and net[0] == UNORDERED


def _holder(net: Net, known: Leads, task: Atom, search: Any) -> int:
    """The position (in NET's leads) of the first element of the wide ``:unordered`` NET that holds
    TASK, searching complex elements with SEARCH(sub) -> found?; len(leads) if none."""
    leads = known.leads
    try:
        i = leads.index(task)
    except ValueError:
        i = len(leads)
    for c in known.complex:
        if c > i:
            break
        if search(net[c + 1]):
            return c
    return i


def _changed(known: Leads, i: int, lead: Any) -> Leads:
    """KNOWN with element I's lead now LEAD."""
    complex_ = known.complex
    if (lead is None) != (known.leads[i] is None):
        complex_ = tuple(sorted(set(complex_) ^ {i}))
    return Leads(known.leads[:i] + (lead,) + known.leads[i + 1:], complex_)


def replace_in_root(net: Net, task: Atom, reduction: Net, known: Leads | None) -> tuple[Net, Leads | None]:
    """:func:`replace_task_main_list` of the root NET, with the root's leads KNOWN (or None):
    the new network and its leads (None unless it is a wide ``:unordered`` network).

    The same element is replaced as by scanning: the first, in order, that
    holds TASK where replacing can reach it.
    """
    if task is None or not net or len(net) <= _WIDE or net[0] != UNORDERED:
        return replace_task_main_list(net, task, reduction)[0], None
    known = _leads(net, known)
    i = _holder(net, known, task, lambda sub: replace_task_main_list(sub, task, reduction, False)[1])
    if i == len(known.leads):
        return net, known
    sub = net[i + 1]
    new = reduction if sub[0] == TASK else replace_task_main_list(sub, task, reduction, False)[0]
    return net[:i + 1] + (new,) + net[i + 2:], _changed(known, i, _lead(new))


def replace_task_main_list(net: Net, task: Atom, reduction: Net, root: bool = True) -> tuple[Net, bool]:
    if task is None or net == () or net is None:
        return net, False
    if net == task:
        return reduction, True
    kind = net[0]
    if kind == UNORDERED:
        for idx in range(1, len(net)):
            sub = net[idx]
            if sub[0] == TASK:
                if sub != task:
                    continue
                new = reduction
            else:
                if sub[0] == ORDERED and _ordered_miss(sub, task):
                    continue
                new, f = replace_task_main_list(sub, task, reduction, False)
                if not f:
                    continue
            return _wrap(net[:idx] + (new,) + net[idx + 1:], root), True
        return net, False
    if kind == ORDERED:
        if len(net) < 2:
            return net, False
        new, found = replace_task_main_list(net[1], task, reduction, False)
        return _wrap((ORDERED, new) + net[2:], root), found
    return net, False


def _find_next(task: Atom, net: Net) -> tuple[list[Atom], bool, bool]:
    """SHOP2's FIND-NEXT-MAIN-LIST: (tasks that become ready, found?, go-next?)."""
    if net == () or net is None:
        return [], False, True
    kind = net[0]
    if kind == UNORDERED:
        for sub in net[1:]:
            if sub == task:
                return [], True, len(net) <= 2
            if sub[0] == TASK:
                continue
            if sub[0] == ORDERED and len(sub) > 1 and sub[1][0] == TASK and sub[1] != task:
                continue
            ans, found, go_next = _find_next(task, sub)
            if found:
                return ans, True, bool(go_next and len(net) <= 2)
        return [], False, True
    if kind == ORDERED:
        second = net[1] if len(net) > 1 else ()
        if second == task:
            if len(net) <= 2:
                return [], True, True
            return get_top_tasks(net[2]), True, False
        ans, found, go_next = _find_next(task, second)
        if found:
            if go_next:
                if len(net) <= 2:
                    return ans, True, True
                return get_top_tasks(net[2]), True, False
            return ans, True, False
        return [], False, False
    return [], False, True


def _delete(net: Net, task: Atom, deleted: bool, root: bool = True) -> tuple[Net, Any]:
    """SHOP2's DELETE-TASK-MAIN-LIST, without mutation: (new net, result)."""
    if net == () or net is None:
        return net, None
    kind = net[0]
    if kind == UNORDERED:
        out = [UNORDERED]
        for sub in net[1:]:
            if sub[0] == TASK:
                if not deleted and sub == task:
                    deleted = True
                else:
                    out.append(sub)
                continue
            if deleted or (sub[0] == ORDERED and len(sub) > 1 and sub[1][0] == TASK and sub[1] != task):
                out.append(sub)
                continue
            new, cur = _delete(sub, task, deleted, False)
            deleted = bool(deleted or cur)
            if (new is None or len(new) <= 1) or cur == TASK:
                continue
            out.append(new)
        return _wrap(tuple(out), root), deleted
    if kind == ORDERED:
        if len(net) < 2:
            return net, deleted
        new, cur = _delete(net[1], task, deleted, False)
        deleted = bool(deleted or cur)
        if (new is None or len(new) <= 1) or cur == TASK:
            return _wrap((ORDERED,) + net[2:], root), deleted
        return _wrap((ORDERED, new) + net[2:], root), deleted
    if kind == TASK:
        if not deleted and net == task:
            return net, TASK
        return net, None
    return net, None


def _find_next_wide(task: Atom, net: Net, known: Leads) -> tuple[list[Atom], bool, bool]:
    """:func:`_find_next` of a wide ``:unordered`` root NET: only the element holding TASK is
    searched (searching the others finds nothing and changes nothing)."""
    i = _holder(net, known, task, lambda sub: _find_next(task, sub)[1])
    if i == len(net) - 1:
        return [], False, True
    sub = net[i + 1]
    if sub == task:
        return [], True, False
    ans, _found, _go_next = _find_next(task, sub)
    return ans, True, False


def _settled(chain: Net) -> bool:
    """Whether :func:`_delete` rebuilds the ``:ordered`` chain CHAIN (one led by a task, see
    :func:`_lead`), when the task deleted is not its lead, as an equal network.

    It does unless a level holds one element (then the level is dropped
    for its element) or the lead is not a task of a name: a wide network's
    chains, reductions that went through a replacement, are mostly such,
    and are kept as they are instead of being rebuilt at every deletion.
    """
    n = chain
    while n[0] == ORDERED:
        if len(n) < 3:
            return False
        n = n[1]
    return len(n) >= 2


def _delete_wide(net: Net, task: Atom, known: Leads) -> tuple[Net, Leads | None]:
    """:func:`_delete` of a wide ``:unordered`` root NET and its new leads: the elements after
    the one holding TASK are kept as they are without being looked at."""
    k = _holder(net, known, task, lambda sub: _delete(sub, task, False, False)[1])
    leads = known.leads
    out = [UNORDERED]
    new_leads: list[Any] = []
    for j, sub in enumerate(net[1:k + 1]):
        # as _delete: elements before the one holding TASK are rebuilt (and dropped if empty)
        if sub[0] == TASK or (sub[0] == ORDERED and len(sub) > 1 and sub[1][0] == TASK) or (
                leads[j] and _settled(sub)):
            out.append(sub)
            new_leads.append(leads[j])
            continue
        new, _cur = _delete(sub, task, False, False)
        if new is None or len(new) <= 1:
            continue
        out.append(new)
        new_leads.append(_lead(new))
    if k < len(net) - 1:
        sub = net[k + 1]
        if sub[0] != TASK:
            new, cur = _delete(sub, task, False, False)
            if not ((new is None or len(new) <= 1) or cur == TASK):
                out.append(new)
                new_leads.append(_lead(new))
        out.extend(net[k + 2:])
        new_leads.extend(leads[k + 1:])
    result = tuple(out)
    if not _is_wide(result):
        return result, None
    return result, Leads(tuple(new_leads), tuple([i for i, x in enumerate(new_leads) if x is None]))


def delete_in_root(top: list[Atom], net: Net, task: Atom, known: Leads | None) -> tuple[list[Atom], Net, Leads | None]:
    """:func:`delete_task_top_list` with the root's leads KNOWN (or None): the new top tasks,
    network and its leads (see :func:`replace_in_root`)."""
    if not net or len(net) <= _WIDE or net[0] != UNORDERED:
        if net and net[0] == ORDERED and len(net) > 1:
            inner = net[1]
            if type(inner) is tuple and len(inner) > 1 and inner[0] == ORDERED and inner[1] == task:
                return (*_delete_second(top, net, inner, task), None)
        return (*delete_task_top_list(top, net, task), None)
    known = _leads(net, known)
    ready, _found, _go = _find_next_wide(task, net, known)
    new_top = remove_first(top, task) + ready
    new_net, new_known = _delete_wide(net, task, known)
    if new_top and new_top[0] is None:
        new_top = new_top[1:]
    return new_top, new_net, new_known


def _delete_second(top: list[Atom], net: Net, inner: Net, task: Atom) -> tuple[list[Atom], Net]:
    """:func:`delete_task_top_list` of TASK, the first element of INNER, the ``:ordered`` first
    element of the ``:ordered`` root NET: the usual shape of a network of ``:ordered`` methods
    (SHOP2's blocks domain), done without a call per level."""
    # FIND-NEXT: the next element of INNER, else the root's next, becomes ready
    if len(inner) > 2:
        ready = get_top_tasks(inner[2])
    elif len(net) > 2:
        ready = get_top_tasks(net[2])
    else:
        ready = []
    rest = (ORDERED,) + inner[2:]
    if len(rest) == 2:
        rest = rest[1]  # _wrap
    new = (ORDERED,) + net[2:] if len(rest) <= 1 else (ORDERED, rest) + net[2:]
    new_top = remove_first(top, task) + ready
    if new_top and new_top[0] is None:
        new_top = new_top[1:]
    return new_top, new


def delete_task_top_list(top: list[Atom], net: Net, task: Atom) -> tuple[list[Atom], Net]:
    ready, _found, _go = _find_next(task, net)
    new_top = remove_first(top, task) + ready
    new_net, _ = _delete(net, task, False)
    if new_top and new_top[0] is None:
        new_top = new_top[1:]
    return new_top, new_net


def _already_immediate(r: Net) -> bool:
    if r == () or r is None:
        return False
    kind = r[0]
    if kind == TASK:
        return len(r) > 1 and r[1] == IMMEDIATE
    if kind == ORDERED:
        return len(r) > 1 and _already_immediate(r[1])
    if kind == UNORDERED:
        return any(_already_immediate(x) for x in r[1:])
    return False


def force_immediate_reduction(r: Net) -> list[Net]:
    """The reductions of R with their first task(s) made :immediate."""
    if r == () or r is None:
        return []
    if _already_immediate(r):
        return [r]
    kind = r[0]
    if kind == TASK:
        return [(TASK, IMMEDIATE) + r[1:]]
    if kind == ORDERED:
        if len(r) < 2:
            return []
        return [(ORDERED, term) + r[2:] for term in force_immediate_reduction(r[1])]
    if kind == UNORDERED:
        items = r[1:]
        out: list[Net] = []
        for i, item in enumerate(items):
            for forced in force_immediate_reduction(item):
                out.append((UNORDERED,) + items[:i] + (forced,) + items[i + 1:])
        return out
    return []


def get_immediate(top: list[Atom]) -> Atom | None:
    """The first top task that is :immediate or ``!!INOP``, or None.

    Asked at every search node of a top list that may be 60 tasks long: one
    compiled loop over the second elements, which raises nothing when none
    is (``list.index`` did, and a raised exception costs a traceback).
    """
    for task in top:
        second = task[1]
        if type(second) is str and second in (IMMEDIATE, INOP):
            return task
    return None


def all_tasks(net: Net) -> list[Atom]:
    """Every task of NET, in the order written."""
    if net == () or net is None:
        return []
    if net[0] == TASK:
        return [net]
    out: list[Atom] = []
    for sub in net[1:]:
        out.extend(all_tasks(sub))
    return out


def net_depth(net: Net, limit: int) -> int:
    """How many levels NET nests (a task is 1, ``(:ordered task)`` 2, nothing 0), counted without recursion.

    The planner bounds every network by this (see ``shop.stack.network_depth_limit``), so it must not
    itself recurse; it counts each reduction the search makes, so a method's usual reduction (tasks,
    or containers of tasks, in a container) is counted without allocating anything. It stops
    counting once past LIMIT and returns what it reached (more than LIMIT).
    """
    if type(net) is not tuple:
        return 0
    t: tuple[Any, ...] = net
    n = len(t)
    if n == 0:
        return 0
    if t[0] == TASK:
        return 1
    deepest = 1
    for i in range(1, n):
        sub = t[i]
        if type(sub) is not tuple or len(sub) == 0:
            continue
        if sub[0] == TASK:
            if deepest < 2:
                deepest = 2
            continue
        d = 1 + _container_depth(sub, limit)
        if d > deepest:
            deepest = d
            if deepest > limit:
                return deepest
    return deepest


def _container_depth(net: tuple[Any, ...], limit: int) -> int:
    """:func:`net_depth` of the container NET (``:ordered`` or ``:unordered``), by a loop over its levels."""
    deepest = 1
    for i in range(1, len(net)):
        sub = net[i]
        if type(sub) is tuple and len(sub) > 0:
            if sub[0] != TASK:
                break
            deepest = 2
    else:
        return deepest
    nets: list[tuple[Any, ...]] = [net]
    places: list[int] = [1]
    while nets:
        top = nets[-1]
        at = places[-1]
        if at >= len(top):
            nets.pop()
            places.pop()
            continue
        places[-1] = at + 1
        sub = top[at]
        if type(sub) is not tuple or len(sub) == 0:
            continue
        level = len(nets) + 1
        if level > deepest:
            deepest = level
            if deepest > limit:
                return deepest
        if sub[0] != TASK:
            nets.append(sub)
            places.append(1)
    return deepest
