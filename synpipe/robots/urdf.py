"""Robot kinematics from URDF (and xacro) files, into :class:`~synpipe.robots.tree.KinematicTree`.

The file is parsed by ``yourdfpy`` (a maintained URDF parser; ``xacro`` files are expanded by
the ``xacro`` package first); this module only turns the parsed joints into the tree's arrays
and checks what a parser lets through (a missing link, a loop, a NaN, an unknown mimic target),
naming the file, the line and the element.

What becomes of each URDF element
---------------------------------
- The tree is the subtree below ``root_link`` (the robot's palm link for a hand; by default the
  URDF's root).  Joints above it (the Shadow hand's wrist) do not move anything in its frame and
  are left out.
- ``fixed`` joints are folded into the origin of the next moving joint (or into the tip offset);
  ``revolute`` and ``continuous`` joints become tree joints, ``pre = (fixed transforms) @ origin``
  and the joint's axis.  ``prismatic``, ``planar`` and ``floating`` joints are refused.
- ``<mimic joint=J multiplier=a offset=b>``: ``q = a q_J + b``, the coupling ``q = S m + q0``
  with one motor per actuated (non-mimic) joint (:func:`~synpipe.robots.tree.coupling_from_mimic`);
  a mimic of a mimic is followed to its actuated joint.
- ``<limit lower upper>`` of a revolute joint: the joint limits (a continuous joint has none).
  The motor limits are those of the actuated joints intersected with what the mimic joints'
  own limits allow (:meth:`~synpipe.robots.tree.KinematicTree.with_coupling`).
- Tips: the links named in ``tips``, else every leaf link that a joint moves.  A tip is the
  link's frame, fixed to its nearest moving joint.  A tip link whose frame is that joint's own
  frame (the fingertip only exists in the link's mesh) is refused: name a link beyond it.
- Chains: the joints that move exactly one tip form that tip's chain (a finger); a joint that
  moves several (the SVH's palm joint) is a chain of its own.  The first joint of a chain keeps
  its placement on the palm when the tree is scaled (:meth:`KinematicTree.scaled`).
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.errors import FormatError
from synpipe.robots.tree import KinematicTree, RobotModelError, _finish, coupling_from_mimic

__all__ = ["PalmChoice", "UrdfError", "UrdfModel", "choose_palm_link", "read_urdf", "urdf_files",
           "urdf_text"]

_MOVING = ("revolute", "continuous")


class UrdfError(FormatError, RobotModelError):
    """A URDF (or xacro) file that cannot be a kinematic tree: the message names file and element."""


@dataclass(frozen=True, eq=False)
class UrdfModel:
    """A URDF read into a tree, with what was taken from where.

    Attributes
    ----------
    tree : KinematicTree
        Joints in depth-first order from ``root_link`` (children in document order), motors the
        actuated joints in the same order, tips named as asked (``tips``) or by their link.
    path : Path
    root_link : str
    tip_links : dict tip name -> link name
    left_out : tuple of str
        Joints of the file that are not in the tree (above ``root_link``, or moving no tip).
    """

    tree: KinematicTree
    path: Path
    root_link: str
    tip_links: dict[str, str]
    left_out: tuple[str, ...]


def _read_text(path: Path) -> tuple[str, tuple[Path, ...]]:
    """The URDF text of ``path`` and the other files its expansion read (a xacro's includes and
    ``load_yaml`` files, as ``xacro`` records them; none for a plain URDF)."""
    if not path.is_file():
        raise UrdfError(f"{path}: expected a URDF or xacro file, got no such file")
    if path.suffix == ".xacro":
        import xacro

        try:
            doc = xacro.process_file(str(path))
        except Exception as exc:  # xacro raises its own XacroException and xml errors
            raise UrdfError(f"{path}: expected a xacro file that expands, got {exc}") from None
        # xacro.all_includes: every file the expansion opened (what ``xacro --deps`` prints),
        # relative paths resolved against the including file as xacro did
        read = tuple(dict.fromkeys(Path(f).resolve() for f in xacro.all_includes))
        return str(doc.toxml()), tuple(f for f in read if f != path.resolve())
    try:
        return path.read_text(encoding="utf-8"), ()
    except (OSError, UnicodeDecodeError) as exc:
        raise UrdfError(f"{path}: expected a readable UTF-8 URDF file, got {exc}") from None


def urdf_text(path: Path | str) -> str:
    """The URDF of ``path``: the file's text, or a xacro's expansion."""
    return _read_text(Path(path))[0]


def urdf_files(path: Path | str) -> tuple[Path, ...]:
    """The files the URDF of ``path`` is made of besides ``path`` itself: the files a xacro
    includes (recursively, and any ``load_yaml``), as absolute paths in the order read.  A
    stage declares them (:meth:`~synpipe.engine.context.StageContext.depends_on`) so that
    editing one reruns it."""
    return _read_text(Path(path))[1]


def _parse(text: str, path: Path) -> tuple[Any, dict[tuple[str, str], int]]:
    """The yourdfpy robot, and ``(tag, name) -> line`` of the file's ``link`` and ``joint``
    elements for messages (none for a xacro: its expansion is one line, not the file's)."""
    from lxml import etree

    try:
        root = etree.fromstring(text.encode("utf-8"))
    except etree.XMLSyntaxError as exc:
        raise UrdfError(f"{path}:{exc.lineno}: expected XML, got {exc.msg}") from None
    if root.tag != "robot":
        raise UrdfError(f"{path}:{root.sourceline}: expected a <robot> element, got <{root.tag}>")
    lines: dict[tuple[str, str], int] = {}
    if path.suffix != ".xacro":
        for el in root.iter("link", "joint"):
            name = el.get("name")
            if name is not None and el.sourceline is not None:
                lines.setdefault((str(el.tag), name), int(el.sourceline))
    import yourdfpy

    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(text.encode("utf-8")), build_scene_graph=False,
                                  load_meshes=False, build_collision_scene_graph=False,
                                  load_collision_meshes=False)
    except Exception as exc:  # yourdfpy raises ValueError, KeyError, AttributeError, ...
        raise UrdfError(f"{path}: expected a URDF robot, got {type(exc).__name__}: {exc}") from None
    return urdf.robot, lines


@dataclass(frozen=True)
class PalmChoice:
    """The palm link of a hand URDF (:func:`choose_palm_link`) and how it was chosen.

    Attributes
    ----------
    link : str
        The link whose frame is the hand's root frame (``read_urdf(root_link=link)``).
    how : str
        One sentence: which link and by which rule (for the stage's report and its log).
    warning : str or None
        Set where the rule could not confirm the link (no link of its rigid body is named like a
        palm, or a link named like a palm lies elsewhere): names the link used and how to set
        ``palm_link``.
    """

    link: str
    how: str
    warning: str | None = None


def _is_palm_name(link: str) -> bool:
    return "palm" in link.lower()


def choose_palm_link(path: Path | str, tip_links: Sequence[str], palm_link: str | None = None
                     ) -> PalmChoice:
    """The palm link of the hand in ``path`` whose fingertips are the links ``tip_links``.

    The rule, where ``palm_link`` is not given: find the link where the fingertips' chains meet
    (the deepest link that every tip link hangs below) and take the links fixed to it (joined by
    ``fixed`` joints only, one rigid body); the palm is that body's top link, the one nearest the
    file's root.  The Shadow hand's file is rooted at a world link and its forearm, whose wrist
    joints would otherwise move the palm frame; its fingers meet at ``palm``.  The choice is
    checked by name: a link named like ``*palm*`` (any case) should be in that body (the
    Allegro's ``palm`` is a fixed child of ``base_link``, where its fingers attach).  Where no
    link of the body is, or one lies outside it, :attr:`PalmChoice.warning` says which link is
    used and how to set ``palm_link``.

    Raises
    ------
    UrdfError
        The file does not parse, or a tip link is not among its links.
    """
    path = Path(path)
    if palm_link is not None:
        return PalmChoice(palm_link, f"palm link {palm_link!r} (palm_link)")
    text, _ = _read_text(path)
    robot, _ = _parse(text, path)
    links = [str(lk.name) for lk in robot.links]
    parent: dict[str, tuple[str, str]] = {str(j.child): (str(j.parent), str(j.type)) for j in robot.joints}

    def chain(lk: str) -> list[str]:  # lk's ancestors, nearest first (a loop stops the walk)
        up: list[str] = []
        while lk in parent and parent[lk][0] not in up and len(up) <= len(links):
            lk = parent[lk][0]
            up.append(lk)
        return up

    missing = [t for t in tip_links if t not in set(links)]
    if missing:
        raise UrdfError(f"{path}: tip links: expected links of the file, got {missing}")
    chains = [chain(t) for t in tip_links]
    common = [lk for lk in chains[0] if all(lk in c for c in chains[1:])] if chains else []
    if not common:
        raise UrdfError(f"{path}: expected the tip links {list(tip_links)} to hang below one link (the "
                        f"palm), got no common ancestor; set palm_link")
    meet = common[0]
    # the palm's rigid body: the links joined to it by fixed joints only; its top link is the palm
    body = {meet}
    grew = True
    while grew:
        grew = False
        for child, (par, kind) in parent.items():
            if kind == "fixed" and (par in body) != (child in body):
                body |= {par, child}
                grew = True
    palm = next(lk for lk in links if lk in body and (lk not in parent or parent[lk][0] not in body))
    named = [lk for lk in links if _is_palm_name(lk)]
    how = (f"palm link {palm!r}: the top link of the rigid body where the fingertips' chains meet"
           + (f" ({meet!r})" if meet != palm else "") + " (set palm_link to choose another)")
    elsewhere = [lk for lk in named if lk not in body]
    if elsewhere:
        return PalmChoice(palm, how, f"{path}: the palm is link {palm!r}, atop the rigid body where "
                          f"the fingertips' chains meet, but {elsewhere} is named like a palm; set "
                          f"palm_link: <link> to root the hand elsewhere")
    if not [lk for lk in named if lk in body]:
        return PalmChoice(palm, how, f"{path}: no link is named like a palm; the palm is link "
                          f"{palm!r}, atop the rigid body where the fingertips' chains meet; if "
                          f"that is not the palm, set palm_link: <link>")
    return PalmChoice(palm, how)


def read_urdf(path: Path | str, *, root_link: str | None = None,
              tips: Mapping[str, str] | Sequence[str] | None = None, name: str | None = None
              ) -> UrdfModel:
    """A URDF (or xacro) file as a kinematic tree (see the module docstring).

    Parameters
    ----------
    path : path
        ``.urdf`` or ``.xacro``.
    root_link : str, optional
        The link whose frame is the tree's root frame (a hand's palm link); the URDF's root by
        default.
    tips : mapping tip name -> link name, or sequence of link names, optional
        The tip frames; every leaf link that a joint moves by default (named by its link).
    name : str, optional
        The tree's name; the URDF robot's by default.

    Raises
    ------
    UrdfError
        One line naming the file, the line and the element: not XML, a joint whose parent or
        child link does not exist, a link that is the child of two joints or a loop, a non-
        finite origin or axis, a joint type that is not revolute/continuous/fixed, a mimic of
        an unknown or fixed joint, a tip link that is not below ``root_link`` or has no frame
        beyond its last joint.
    """
    path = Path(path)
    text, _ = _read_text(path)
    robot, lines = _parse(text, path)

    def where(tag: str, el_name: str) -> str:
        line = lines.get((tag, el_name))
        return f"{path}:{line}: {tag} {el_name!r}" if line else f"{path}: {tag} {el_name!r}"

    links = [str(lk.name) for lk in robot.links]
    link_set = set(links)
    joints = list(robot.joints)
    joint_of_child: dict[str, Any] = {}
    children: dict[str, list[Any]] = {lk: [] for lk in links}
    for j in joints:
        for role in ("parent", "child"):
            lk = str(getattr(j, role))
            if lk not in link_set:
                raise UrdfError(f"{where('joint', j.name)}: expected its {role} link {lk!r} among the "
                                f"file's links, got no such link")
        if str(j.child) in joint_of_child:
            raise UrdfError(f"{where('joint', j.name)}: expected link {j.child!r} to be the child of one "
                            f"joint, got also {joint_of_child[str(j.child)].name!r}")
        joint_of_child[str(j.child)] = j
        children[str(j.parent)].append(j)
        origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=np.float64)
        if not np.all(np.isfinite(origin)):
            raise UrdfError(f"{where('joint', j.name)}: expected a finite <origin>, got "
                            f"{origin[:3, 3].tolist()} / rotation {origin[:3, :3].ravel().tolist()}")
    # a loop: following parents from some link comes back to it (then no link is a root of it)
    for start in links:
        up = [start]
        lk = start
        while lk in joint_of_child:
            lk = str(joint_of_child[lk].parent)
            if lk in up:
                loop = " -> ".join(up[up.index(lk):] + [lk])
                raise UrdfError(f"{where('link', lk)}: expected a tree of links, got a joint loop "
                                f"{loop}")
            up.append(lk)
    roots = [lk for lk in links if lk not in joint_of_child]
    if root_link is None:
        if len(roots) != 1:
            raise UrdfError(f"{path}: expected one root link, got {roots}; name the palm link "
                            f"(palm_link / root_link)")
        root_link = roots[0]
    elif root_link not in link_set:
        raise UrdfError(f"{path}: expected the root (palm) link {root_link!r} among the links, got "
                        f"no such link; links: {links}")

    # depth-first from the root: moving joints with their folded fixed transforms
    j_names: list[str] = []
    j_parent: list[int] = []
    j_pre: list[np.ndarray] = []
    j_axis: list[np.ndarray] = []
    j_lo: list[float] = []
    j_hi: list[float] = []
    j_urdf: list[Any] = []
    link_frame: dict[str, tuple[int, np.ndarray]] = {root_link: (-1, np.eye(4))}
    stack = list(reversed(children[root_link]))  # popped in document order, depth first
    while stack:
        j = stack.pop()
        moving_parent, T = link_frame[str(j.parent)]
        origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=np.float64)
        jt = str(j.type)
        if jt == "fixed":
            link_frame[str(j.child)] = (moving_parent, T @ origin)
        elif jt in _MOVING:
            axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=np.float64)
            norm = float(np.linalg.norm(axis)) if np.all(np.isfinite(axis)) else math.nan
            if not (np.isfinite(norm) and norm > 0):
                raise UrdfError(f"{where('joint', j.name)}: expected a finite non-zero <axis>, got "
                                f"{axis.tolist()}")
            lo, hi = -math.inf, math.inf
            if jt == "revolute":
                if j.limit is None or j.limit.lower is None or j.limit.upper is None:
                    raise UrdfError(f"{where('joint', j.name)}: expected <limit lower upper> on a "
                                    f"revolute joint, got none")
                lo, hi = float(j.limit.lower), float(j.limit.upper)
                if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                    raise UrdfError(f"{where('joint', j.name)}: expected finite limits lower <= "
                                    f"upper, got [{lo}, {hi}]")
            j_names.append(str(j.name))
            j_parent.append(moving_parent)
            j_pre.append(T @ origin)
            j_axis.append(axis / norm)
            j_lo.append(lo)
            j_hi.append(hi)
            j_urdf.append(j)
            link_frame[str(j.child)] = (len(j_names) - 1, np.eye(4))
        else:
            raise UrdfError(f"{where('joint', j.name)}: expected a revolute, continuous or fixed "
                            f"joint, got type {jt!r}")
        stack.extend(reversed(children[str(j.child)]))

    # tips
    if tips is None:
        moved_leaves = [lk for lk in links if lk in link_frame and not children[lk]
                        and link_frame[lk][0] >= 0]
        tip_map = {lk: lk for lk in moved_leaves}
    elif isinstance(tips, Mapping):
        tip_map = {str(k): str(v) for k, v in tips.items()}
    else:
        tip_map = {str(v): str(v) for v in tips}
    if not tip_map:
        raise UrdfError(f"{path}: expected tip links below {root_link!r} that a joint moves, got none")
    tip_names: list[str] = []
    tip_parents: list[int] = []
    tip_offsets: list[np.ndarray] = []
    for tname, lk in tip_map.items():
        if lk not in link_set:
            raise UrdfError(f"{path}: tip {tname!r}: expected a link named {lk!r}, got no such link")
        if lk not in link_frame:
            raise UrdfError(f"{where('link', lk)}: tip {tname!r}: expected a link below the root link "
                            f"{root_link!r}, got one outside that subtree")
        parent, T = link_frame[lk]
        if parent < 0:
            raise UrdfError(f"{where('link', lk)}: tip {tname!r}: expected a link that a joint moves, "
                            f"got one fixed to {root_link!r}")
        if np.allclose(T[:3, 3], 0.0, atol=1e-12) and lk == str(j_urdf[parent].child):
            raise UrdfError(f"{where('link', lk)}: tip {tname!r}: expected a tip frame beyond joint "
                            f"{j_names[parent]!r} (a fixed tip link), got the joint's own frame: the "
                            f"fingertip is only in the link's mesh; name a tip link in tips")
        tip_names.append(tname)
        tip_parents.append(parent)
        tip_offsets.append(T)

    # keep only the joints that move a tip
    nj = len(j_names)
    moves = np.zeros((nj, len(tip_names)), dtype=bool)
    for t, p in enumerate(tip_parents):
        k = p
        while k >= 0:
            moves[k, t] = True
            k = j_parent[k]
    keep = np.nonzero(moves.any(axis=1))[0]
    left_out = [str(j.name) for j in joints if str(j.type) != "fixed" and str(j.name) not in
                {j_names[k] for k in keep}]
    new_index = {int(k): i for i, k in enumerate(keep)}
    names = [j_names[k] for k in keep]
    parents = [new_index.get(j_parent[k], -1) for k in keep]
    chain_names: list[str] = []
    chain_of: list[int] = []
    for k in keep.tolist():
        moved = np.nonzero(moves[k])[0]
        chain = tip_names[int(moved[0])] if moved.size == 1 else j_names[k]
        if chain not in chain_names:
            chain_names.append(chain)
        chain_of.append(chain_names.index(chain))

    # mimic joints -> coupling over the kept joints
    by_name = {str(j.name): j for j in joints}
    mimic: dict[str, tuple[str, float, float]] = {}
    for k in keep.tolist():
        j = j_urdf[k]
        if j.mimic is None:
            continue
        a, b = 1.0, 0.0
        cur = j
        seen = {str(j.name)}
        while cur.mimic is not None:
            master = str(cur.mimic.joint)
            mult = 1.0 if cur.mimic.multiplier is None else float(cur.mimic.multiplier)
            off = 0.0 if cur.mimic.offset is None else float(cur.mimic.offset)
            if not (math.isfinite(mult) and math.isfinite(off)):
                raise UrdfError(f"{where('joint', j.name)}: expected a finite mimic multiplier and "
                                f"offset, got {mult} and {off}")
            if master not in by_name:
                raise UrdfError(f"{where('joint', cur.name)}: expected <mimic joint> to name a joint of "
                                f"the file, got {master!r}")
            if str(by_name[master].type) not in _MOVING:
                raise UrdfError(f"{where('joint', cur.name)}: expected <mimic joint> to name a moving "
                                f"joint, got the {by_name[master].type} joint {master!r}")
            if master in seen:
                raise UrdfError(f"{where('joint', j.name)}: expected mimic joints to end at an actuated "
                                f"joint, got a mimic loop through {master!r}")
            seen.add(master)
            a, b = a * mult, a * off + b
            cur = by_name[master]
        if str(cur.name) not in names:
            raise UrdfError(f"{where('joint', j.name)}: expected its mimic master {cur.name!r} to move a "
                            f"tip below {root_link!r}, got a joint outside that subtree or moving no tip")
        mimic[str(j.name)] = (str(cur.name), a, b)
    actuated = [n for n in names if n not in mimic]
    coupling = coupling_from_mimic(names, actuated, mimic) if mimic else None
    robot_name = name or str(robot.name or path.stem)
    tree = _finish(robot_name, names, parents, chain_of, chain_names,
                   [np.eye(4) for _ in chain_names], [j_pre[k] for k in keep],
                   [j_axis[k] for k in keep], [np.eye(4) for _ in keep],
                   [j_lo[k] for k in keep], [j_hi[k] for k in keep], tip_names,
                   [new_index[p] for p in tip_parents], tip_offsets, coupling, f"{path.name} (URDF)")
    return UrdfModel(tree=tree, path=path, root_link=root_link, tip_links=dict(tip_map),
                     left_out=tuple(left_out))

