"""Flip random bytes in the chunks of a copy of a bag and count what ``ppf-tma bag`` notices.

Run as ``python test/helpers/bag_flips.py [BAG] [--flips 20] [--seed 0] [--region chunks]``
(``make setup`` first); ``test/test_bag_integrity.py`` runs it on a sample bag.  For each flip
(one byte XORed with a random non-zero value, at a random offset inside the chosen region of
the mcap file), every command is run on the damaged copy and classified:

* ``detected``: exit status 2 with one ``truncated or corrupt bag`` line;
* ``changed``: exit 0 but the estimates differ from those of the undamaged bag (``track``);
* ``undetected``: exit 0 and, for ``track``, the same estimates (for ``info``: exit 0).

Regions: ``chunks`` (inside the chunk records, headers included), ``indexes`` (the message
index records after each chunk), ``summary`` (from the summary section to the footer's CRC).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import random
import shutil
import struct
import sys
import tempfile
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ppf_tma.cli import main as ppf_tma

REPO = Path(__file__).resolve().parents[2]
DEFAULT_BAG = REPO / "bags" / "paper_gaussian"
TRACK_ARGS = ("--particles", "300", "--seed", "0", "--quiet")
OUTCOMES = ("detected", "changed", "undetected")


@dataclass
class Outcome:
    """What one command did with one damaged bag.

    :param kind: ``detected``, ``changed`` or ``undetected``.
    :param message: the error line (detected) or ''.
    """

    kind: str
    message: str = ""


@dataclass
class Study:
    """The counts of a flip study: command -> outcome -> count, and every outcome.

    :param commands: the command names, in order.
    :param counts: command -> Counter of outcome kinds.
    :param cases: ``(offset, xor, {command: Outcome})`` per flip.
    """

    commands: list[str]
    counts: dict[str, Counter[str]] = field(default_factory=dict)
    cases: list[tuple[int, int, dict[str, Outcome]]] = field(default_factory=list)

    def table(self) -> str:
        """The counts as a Markdown table."""
        lines = ["| command | " + " | ".join(OUTCOMES) + " |", "|---|---|---|---|"]
        for name in self.commands:
            c = self.counts[name]
            lines.append(f"| `{name}` | " + " | ".join(str(c[k]) for k in OUTCOMES) + " |")
        return "\n".join(lines)


def run_cli(argv: Sequence[str]) -> tuple[int, str, str]:
    """Run ``ppf-tma`` in this process; ``(status, stdout, stderr)`` (argparse exits too)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = ppf_tma(list(argv))
        except SystemExit as exc:  # argparse: an unknown option
            code = int(exc.code) if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


def records(data: bytes) -> list[tuple[int, int, int]]:
    """``(offset, opcode, total length)`` of every record of an mcap file, in file order."""
    out, pos = [], 8
    while pos + 9 <= len(data) - 8:
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        out.append((pos, data[pos], 9 + length))
        pos += 9 + length
    return out


def region_ranges(data: bytes, region: str) -> list[range]:
    """Byte ranges of *region* (``chunks``, ``indexes`` or ``summary``) in an mcap file."""
    recs = records(data)
    if region == "chunks":
        return [range(o, o + n) for o, op, n in recs if op == 0x06]
    if region == "indexes":
        return [range(o, o + n) for o, op, n in recs if op == 0x07]
    if region == "summary":
        (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 20)
        return [range(summary_start, len(data) - 8 - 4)]
    raise ValueError(f"region: must be chunks, indexes or summary, got {region!r}")


def pick_offsets(data: bytes, region: str, flips: int, rng: random.Random) -> list[int]:
    """*flips* distinct random offsets inside *region*."""
    offsets = [i for r in region_ranges(data, region) for i in r]
    return sorted(rng.sample(offsets, flips))


def storage_file(bag: Path) -> Path:
    """The ``.mcap`` file of a bag directory."""
    return next(bag.glob("*.mcap"))


def track_csv(bag: Path, work: Path) -> tuple[int, str, bytes | None]:
    """Run ``bag track`` with a CSV output: ``(status, stderr, csv bytes or None)``."""
    csv = work / "estimates.csv"
    csv.unlink(missing_ok=True)
    code, _, err = run_cli(["bag", "track", str(bag), *TRACK_ARGS, "--csv", str(csv)])
    return code, err, csv.read_bytes() if code == 0 and csv.exists() else None


def classify(code: int, err: str, same: bool) -> Outcome:
    """The outcome of one run (*same*: the estimates equal the undamaged bag's)."""
    if code != 0:
        return Outcome("detected", err.strip().splitlines()[-1] if err.strip() else "")
    return Outcome("undetected" if same else "changed")


def verify_supported() -> bool:
    """Whether this ``bag info`` has ``--verify`` (the study also runs on older code)."""
    code, out, _ = run_cli(["bag", "info", "--help"])
    return code == 0 and "--verify" in out


def run_study(bag: Path, flips: int = 20, seed: int = 0, region: str = "chunks") -> Study:
    """Flip *flips* bytes, one at a time, in copies of *bag*; count what each command does.

    :param bag: an mcap bag directory.
    :param flips: number of damaged copies.
    :param seed: seed of the offsets and XOR values.
    :param region: where to flip (:func:`region_ranges`).
    """
    commands = ["info", *(["info --verify"] if verify_supported() else []), "track"]
    study = Study(commands, {c: Counter() for c in commands})
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix="ppf_tma_flips_") as tmp:
        work = Path(tmp)
        code, err, baseline = track_csv(bag, work)
        if code != 0 or baseline is None:
            raise RuntimeError(f"{bag}: track fails on the undamaged bag: {err.strip()}")
        original = storage_file(bag).read_bytes()
        for offset in pick_offsets(original, region, flips, rng):
            xor = rng.randrange(1, 256)
            copy = work / bag.name
            shutil.rmtree(copy, ignore_errors=True)
            shutil.copytree(bag, copy)
            damaged = bytearray(original)
            damaged[offset] ^= xor
            storage_file(copy).write_bytes(bytes(damaged))
            outcomes = {}
            for name in commands:
                if name == "track":
                    code, err, csv = track_csv(copy, work)
                    outcomes[name] = classify(code, err, csv == baseline)
                else:
                    code, _, err = run_cli(
                        ["bag", *name.split()[:1], str(copy), *name.split()[1:]]
                    )
                    outcomes[name] = classify(code, err, True)
                study.counts[name][outcomes[name].kind] += 1
            study.cases.append((offset, xor, outcomes))
    return study


def main(argv: Sequence[str] | None = None) -> int:
    """Print the study's table and, with ``--cases``, every flip's outcomes."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", nargs="?", type=Path, default=DEFAULT_BAG)
    parser.add_argument("--flips", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--region", default="chunks", help="chunks | indexes | summary")
    parser.add_argument("--cases", action="store_true", help="print every flip")
    args = parser.parse_args(argv)
    study = run_study(args.bag, args.flips, args.seed, args.region)
    print(f"{args.flips} flips in the {args.region} of {args.bag} (seed {args.seed}):")
    print(study.table())
    if args.cases:
        for offset, xor, outcomes in study.cases:
            text = "; ".join(f"{k}: {o.kind} {o.message}".rstrip() for k, o in outcomes.items())
            print(f"offset {offset} xor {xor:#04x}: {text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
