"""TUM RGB-D folder reader: associations.txt, or rgb.txt/depth.txt paired by timestamp."""

from __future__ import annotations

from pathlib import Path

from semnav.config import CameraConfig
from semnav.errors import SourceError
from semnav.sources.frame import FrameFiles, Source, check_increasing

MAX_PAIR_DIFFERENCE = 0.02  # seconds; TUM's associate.py default
MAX_LIST_BYTES = 64 << 20  # a list of a million frames is ~50 MB


def _data_lines(path: Path) -> list[tuple[int, list[str]]]:
    """(line number, fields) of non-comment lines."""
    if not path.is_file():
        raise SourceError(f"{path}: not a regular file")
    if path.stat().st_size > MAX_LIST_BYTES:
        raise SourceError(f"{path}: larger than 64 MiB; not a TUM list file")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as error:
        raise SourceError(f"{path}: cannot read ({error.strerror})") from None
    except UnicodeDecodeError:
        raise SourceError(f"{path}: not a text file") from None
    out = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if line and not line.startswith("#"):
            out.append((number, line.replace(",", " ").split()))
    return out


def _stamp(value: str, path: Path, number: int) -> float:
    try:
        if "_" in value:
            raise ValueError(value)  # Python's float() takes 1_000.5; a timestamp does not
        stamp = float(value)
    except ValueError:
        raise SourceError(f"{path}:{number}: '{value}' is not a timestamp") from None
    if stamp != stamp or stamp in (float("inf"), float("-inf")):
        raise SourceError(f"{path}:{number}: timestamp is not finite")
    return stamp


def read_file_list(path: Path) -> list[tuple[float, str, str]]:
    """(timestamp, filename, 'file:line') of a TUM rgb.txt / depth.txt list."""
    entries = []
    for number, fields in _data_lines(path):
        if len(fields) < 2:
            raise SourceError(f"{path}:{number}: expected 'timestamp filename'")
        entries.append((_stamp(fields[0], path, number), fields[1], f"{path}:{number}"))
    check_increasing([e[0] for e in entries], [e[2] for e in entries])
    return entries


def associate(
    rgb: list[tuple[float, str, str]],
    depth: list[tuple[float, str, str]],
    max_difference: float = MAX_PAIR_DIFFERENCE,
) -> list[tuple[float, str, float, str]]:
    """Pairs colour and depth by nearest timestamps within `max_difference`, greedily by
    smallest difference, each image used once (as TUM's associate.py)."""
    import bisect

    depth_stamps = [d[0] for d in depth]
    candidates = []
    for i, (t, _, _) in enumerate(rgb):
        lo = bisect.bisect_left(depth_stamps, t - max_difference)
        hi = bisect.bisect_right(depth_stamps, t + max_difference)
        for j in range(lo, hi):
            candidates.append((abs(depth_stamps[j] - t), i, j))
    candidates.sort()
    used_rgb: set[int] = set()
    used_depth: set[int] = set()
    pairs = []
    for _, i, j in candidates:
        if i in used_rgb or j in used_depth:
            continue
        used_rgb.add(i)
        used_depth.add(j)
        pairs.append((rgb[i][0], rgb[i][1], depth[j][0], depth[j][1]))
    pairs.sort()
    return pairs


class TumSource(Source):
    """A TUM RGB-D sequence folder (rgb/, depth/, rgb.txt, depth.txt, optional
    associations.txt and groundtruth.txt)."""

    name = "tum"

    def __init__(self, root: str | Path, camera: str | Path | CameraConfig | None = None) -> None:
        super().__init__(root, camera)
        associations = self.root / "associations.txt"
        if associations.is_file():
            pairs = []
            where = []
            for number, fields in _data_lines(associations):
                if len(fields) != 4:
                    raise SourceError(
                        f"{associations}:{number}: expected 4 fields "
                        f"'t_rgb rgb_file t_depth depth_file', found {len(fields)}"
                    )
                t_rgb = _stamp(fields[0], associations, number)
                t_depth = _stamp(fields[2], associations, number)
                pairs.append((t_rgb, fields[1], t_depth, fields[3]))
                where.append(f"{associations}:{number}")
            check_increasing([p[0] for p in pairs], where)
        else:
            rgb_list, depth_list = self.root / "rgb.txt", self.root / "depth.txt"
            for path in (rgb_list, depth_list):
                if not path.is_file():
                    raise SourceError(
                        f"{self.root}: no associations.txt and no {path.name}; "
                        "not a TUM RGB-D folder"
                    )
            rgb, depth = read_file_list(rgb_list), read_file_list(depth_list)
            pairs = associate(rgb, depth)
            if not pairs:
                raise SourceError(
                    f"{self.root}: no frames: none of the {len(rgb)} rgb.txt and {len(depth)} "
                    f"depth.txt timestamps pair within {MAX_PAIR_DIFFERENCE * 1000:.0f} ms"
                )
        if not pairs:
            raise SourceError(f"{self.root}: the sequence has no frames")
        self._files = [FrameFiles(t, self.root / r, self.root / d) for t, r, _, d in pairs]
        groundtruth = self.root / "groundtruth.txt"
        if groundtruth.exists() and not groundtruth.is_file():
            raise SourceError(
                f"{groundtruth}: not a regular file (pass --no-evaluate to ignore it)"
            )
        self.groundtruth_path = groundtruth if groundtruth.is_file() else None
