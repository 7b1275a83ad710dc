"""A small fuzzer: seeded mutants of the shipped specs (bytes, tokens, lines) through `fmt`
and `regions`. Every mutant must give exit 0, 1 or 2, never a traceback, within a time limit."""

from __future__ import annotations

import contextlib
import io
import random
import signal
from pathlib import Path

import pytest

from btlang.cli import main

from conftest import SPECS

SOURCES = sorted(p for p in SPECS.iterdir() if p.suffix in (".yaml", ".bt"))
TOKENS = ["(", ")", "[", "]", "{", "}", ":", ",", "-", "*", "**", "/", "wrap(", "sat(", "if", "then", "else",
          "and", "or", "not", "<=", ">", "1e308", "0", "-1", "pi", "\n", "  ", "\t", "\"", "'", "#", "&", "*a",
          "!!str", "\u00e9", "\x00", "switching", "fts(", "sequence", "fallback", "action", "condition"]


def mutate(text: str, rng: random.Random) -> str:
    lines = text.split("\n")
    for _ in range(rng.randint(1, 4)):
        kind = rng.randrange(5)
        if kind == 0 and text:                      # flip a byte
            k = rng.randrange(len(text))
            text = text[:k] + chr(rng.randrange(32, 127)) + text[k + 1:]
        elif kind == 1:                             # insert a token
            k = rng.randrange(len(text) + 1)
            text = text[:k] + rng.choice(TOKENS) + text[k:]
        elif kind == 2 and text:                    # delete a span
            k = rng.randrange(len(text))
            text = text[:k] + text[k + rng.randint(1, 20):]
        elif kind == 3 and len(lines) > 2:          # swap or duplicate lines
            lines = text.split("\n")
            i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
            if rng.random() < 0.5:
                lines.insert(i, lines[j])
            text = "\n".join(lines)
        else:                                       # repeat a slice (bigger, deeper)
            k = rng.randrange(len(text) + 1)
            text = text[:k] + text[k:k + rng.randint(1, 200)] * rng.randint(2, 5) + text[k:]
    return text


class _Timeout(Exception):
    pass


def _run_with_limit(argv: list[str], seconds: int) -> tuple[int, str]:
    def alarm(_signum: int, _frame: object) -> None:
        raise _Timeout

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        err = io.StringIO()
        with contextlib.redirect_stderr(err):  # argparse writes its usage errors to sys.stderr
            code = main(argv, stdout=io.StringIO(), stderr=err)
        return code, err.getvalue()
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _case(argv: list[str], what: str, seconds: int = 10) -> tuple[int, str]:
    """Run one fuzz case under the alarm: a hang or an escaping exception fails the test, naming
    ``what`` was run; otherwise the exit code and stderr, which must hold no traceback."""
    try:
        code, err = _run_with_limit(argv, seconds)
    except _Timeout:
        pytest.fail(f"{argv[0]} took more than {seconds} s on {what}")
    except Exception as exc:  # noqa: BLE001 - any escape is the failure these tests look for
        pytest.fail(f"{argv[0]} raised {exc!r} on {what}")
    assert "Traceback" not in err, (what, err)
    return code, err


def _fuzz(count: int, seed: int, tmp_path: Path) -> None:
    rng = random.Random(seed)
    for n in range(count):
        source = rng.choice(SOURCES)
        path = tmp_path / f"m{n}{source.suffix}"
        path.write_text(mutate(source.read_text(), rng), encoding="utf-8", errors="surrogatepass")
        for command in (["fmt", str(path), "--to", "yaml" if source.suffix == ".bt" else "bt"],
                        ["regions", str(path)]):
            code, _ = _case(command, f"mutant {n} of {source.name} (seed {seed}): {path.read_text()[:2000]}")
            assert code in (0, 1, 2), (command, code)


def test_eighty_mutants_of_the_shipped_specs(tmp_path: Path) -> None:
    _fuzz(80, 0, tmp_path)


@pytest.mark.slow
def test_five_thousand_mutants_of_the_shipped_specs(tmp_path: Path) -> None:
    _fuzz(5000, 1, tmp_path)  # 10^4 cases: each mutant through fmt and regions


# --- structure-level fuzzing: random well-formed trees through every command ------------------------
REGIONS = {"A": "x1 >= 1", "B": "x1 + x2 <= 0", "C": "x2 > 1/2", "G": "x1**2 + x2**2 <= 1/4",
           "O": "abs(x1) > 5/2 or abs(x2) > 5/2"}
PREDICATES = ["A", "B", "C", "G", "not A", "A and C", "B or G", "x2 < -1", "abs(x1) > 2", "x1 - 2*x2 > 1"]


def random_structure(rng: random.Random, nodes: int) -> dict:
    """A random spec whose *structure* varies (kinds, widths, depths, region sharing, switching
    success regions, fts contracts with and without certificates, guarantees or none): the
    mutants above vary the text; these vary what the compiler and the checker must handle."""
    counter = [0]

    def leaf() -> dict:
        counter[0] += 1
        name = f"n{counter[0]}"
        if rng.random() < 0.25:
            return {"condition": name, "success": rng.choice(PREDICATES)}
        out: dict = {"action": name, "controller": rng.choice(["to_origin", "push", "hold"])}
        if rng.random() < 0.15:
            out["success"] = {"switching": {"inner": "G", "outer": rng.choice(["A", "B", "C"])}}
        else:
            out["success"] = rng.choice(PREDICATES)
        if rng.random() < 0.5:
            out["failure"] = rng.choice(PREDICATES)
        if rng.random() < 0.2:
            contract: dict = {"from": rng.choice(["not A", "B", "not C"])}
            if rng.random() < 0.5:
                contract.update({"certificate": "x1**2 + x2**2", "rate": rng.choice(["1/10", "1", "3"])})
            out["fts"] = contract
        return out

    def node(budget: int, depth: int) -> dict:
        if budget <= 1 or depth > 6:
            return leaf()
        kids = rng.randint(1, min(5, budget - 1))
        cuts = sorted(rng.sample(range(1, budget - 1), kids - 1)) if kids > 1 else []
        sizes = [b - a for a, b in zip([0, *cuts], [*cuts, budget - 1])]
        return {rng.choice(["sequence", "fallback"]): [node(s, depth + 1) for s in sizes]}

    spec: dict = {
        "btlang": 1,
        "system": {"states": {"x1": {"bounds": [-3, 3]}, "x2": {"bounds": [-3, 3]}},
                   "inputs": {"u1": {"bounds": [-1, 1]}, "u2": {"bounds": [-1, 1]}},
                   "dynamics": {"x1": "u1", "x2": "u2 - x2/10"}},
        "regions": dict(REGIONS),
        "controllers": {"to_origin": {"outputs": {"u1": "sat(-x1, 1)", "u2": "sat(-x2, 1)"}},
                        "push": {"outputs": {"u1": "1", "u2": "0"}}, "hold": {"outputs": {"u1": "0", "u2": "0"}}},
        "tree": node(nodes, 0),
    }
    if rng.random() < 0.7:
        spec["guarantees"] = {"unsafe": rng.choice(["O", "C"]),
                              "goal": "G", "horizon": 20, "samples": 20}
    return spec


def _structures(count: int, seed: int, tmp_path: Path) -> None:
    import yaml

    rng = random.Random(seed)
    for n in range(count):
        data = random_structure(rng, rng.randint(1, 40))
        path = tmp_path / f"s{n}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        bt = tmp_path / f"s{n}.bt"
        commands = [["fmt", str(path), "--to", "bt", "-o", str(bt)], ["regions", str(path), "--format", "json"],
                    ["graph", str(path)], ["check", str(path)], ["simulate", str(path), "--t-max", "1"]]
        for command in commands:
            code, err = _case(command, f"structure {n} (seed {seed}): {path.read_text()[:3000]}")
            if command[0] in ("fmt", "regions", "graph"):
                # Every generated spec is valid: these must succeed, not just fail cleanly.
                assert code == 0, (command, err, path.read_text()[:3000])
            else:
                assert code in (0, 1, 2), (command, code, err)
        # The .bt written by fmt means the same spec: regions identical from both formats.
        out_yaml, out_bt = io.StringIO(), io.StringIO()
        assert main(["regions", str(path), "--format", "json"], out_yaml, io.StringIO()) == 0
        assert main(["regions", str(bt), "--format", "json"], out_bt, io.StringIO()) == 0
        assert _canonical_json(out_yaml.getvalue()) == _canonical_json(out_bt.getvalue()), n


def _canonical_json(text: str) -> str:
    import json

    return json.dumps(json.loads(text), sort_keys=True)


def test_six_random_structures_through_every_command(tmp_path: Path) -> None:
    _structures(6, 0, tmp_path)


@pytest.mark.slow
def test_three_hundred_random_structures_through_every_command(tmp_path: Path) -> None:
    _structures(300, 1, tmp_path)


# --- odd command-line values and output paths -------------------------------------------------------
ODD_NUMBERS = ["0", "-1", "-0", "nan", "inf", "-inf", "1e-300", "1e300", "abc", "", "0x10", "1_0", "1e9",
               "100000000", "1000001", "2", "0.5", "0.01", "3", " 1", "1.5", "\x00"]
ODD_STATES = ["px=1", "px=1,py=-1", "px=", "=1", "q=1", "px=1>0", "px=nan", "px=1e400", "px=pi/4", "px=sqrt(2)",
              "px=1,,py=2", "px=__import__('os')", "px=1;py=2", "py=10*half"]


def _odd_path(rng: random.Random, tmp_path: Path, suffix: str) -> str:
    folder = tmp_path / "out"
    folder.mkdir(exist_ok=True)
    link = folder / f"link{suffix}"
    if not link.exists() and not link.is_symlink():
        link.symlink_to(folder / "target.txt")
    return str(rng.choice([folder / f"ok{suffix}", folder / "nosuffix", folder, tmp_path / "missing" / f"x{suffix}",
                           link, folder / "odd.xyz"]))


def odd_command(rng: random.Random, tmp_path: Path) -> list[str]:
    """One command line with odd values: the flags of simulate and check, drawn at random."""
    spec = str(SPECS / "robot_door.bt")
    if rng.random() < 0.3:
        argv = ["check", spec]
        for flag in rng.sample(["--samples", "--seed", "--chunk-size", "--workers", "-o", "--format"], rng.randint(1, 3)):
            value = {"-o": lambda: _odd_path(rng, tmp_path, ".txt"), "--format": lambda: rng.choice(["json", "xml", ""])}
            argv += [flag, value.get(flag, lambda: rng.choice(ODD_NUMBERS))()]
        return argv
    # Mostly a valid horizon, so that the other flags are reached.
    t_max = rng.choice(["0.5", "1", "2"]) if rng.random() < 0.8 else rng.choice(ODD_NUMBERS)
    argv = ["simulate", spec, "--t-max", t_max, "--quiet"]
    flags = ["--dt", "--samples", "--x0", "--starts", "--seed", "--chunk-size", "--check-samples", "--integrator",
             "--only", "--trace", "--plot", "-o", "--format", "--workers"]
    for flag in rng.sample(flags, rng.randint(1, 4)):
        value = {
            "--x0": lambda: rng.choice(ODD_STATES), "--starts": lambda: rng.choice(["O", "past_door", "nope", ""]),
            "--integrator": lambda: rng.choice(["rk4", "events", "euler"]),
            "--only": lambda: rng.choice(["to_door_law", "to_goal_law", "nope"]),
            "--trace": lambda: _odd_path(rng, tmp_path, rng.choice([".csv", ".npz", ".json"])),
            "--plot": lambda: _odd_path(rng, tmp_path, ".png"), "-o": lambda: _odd_path(rng, tmp_path, ".txt"),
            "--format": lambda: rng.choice(["json", "text", "yaml"]),
            "--samples": lambda: rng.choice(["1", "5", "0", "-5", "abc", "1e9", "100000000"]),
            "--workers": lambda: rng.choice(["1", "0", "2000", "x"]),
        }.get(flag, lambda: rng.choice(ODD_NUMBERS))()
        argv += [flag, value]
    return argv


def _odd_commands(count: int, seed: int, tmp_path: Path) -> None:
    rng = random.Random(seed)
    for n in range(count):
        argv = odd_command(rng, tmp_path)
        # A whole check of the door robot (its tick counts included) takes seconds: a hang is what
        # the limit catches, so it is loose for check.
        code, err = _case(argv, f"case {n} (seed {seed}): {argv}", seconds=30 if argv[0] == "check" else 10)
        assert code in (0, 1, 2), (argv, code, err)
        if code == 2:
            assert err.strip(), (argv, "an error must say what is wrong")


def test_eight_odd_command_lines(tmp_path: Path) -> None:
    _odd_commands(8, 0, tmp_path)


@pytest.mark.slow
def test_one_thousand_odd_command_lines(tmp_path: Path) -> None:
    _odd_commands(1000, 1, tmp_path)


def test_check_on_a_three_hundred_node_structure_finishes_and_says_what_it_could_not_use(tmp_path: Path) -> None:
    # Its operating regions run to ~1 500 nodes written out: sympy's DPLL on them takes minutes in
    # tree-safety; the truth table of the propositional skeleton decides them at once, and regions
    # past the checker's size limit are over-approximated (tree safety) or named (leaf graph).
    import json

    import yaml

    data = random_structure(random.Random(2), 300)
    data["guarantees"] = {"unsafe": "O", "goal": "G", "horizon": 20, "samples": 20}
    path = tmp_path / "big.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    code, _ = _case(["check", str(path)], "a 300-node structure", seconds=30)
    assert code in (0, 1)
    out = io.StringIO()
    main(["check", str(path), "--format", "json"], out, io.StringIO())
    checks = {c["key"]: c for c in json.loads(out.getvalue())["checks"]}
    assert checks["tree-safety"]["verdict"] in ("proved", "unknown", "refuted")
