"""README.md and docs/*.md: every generated block is what its command gives now, every link
resolves inside the repository, the folder map and the commands table are complete."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.studies.docs_blocks import BLOCKS, Sources, doc_files, find_blocks, stale_blocks, stale_message

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def _stale_report(stale) -> str:
    return "\n".join(stale_message(ROOT, path, name) for path, name, _, _ in stale)


# ------------------------------------------------------------------------ generated blocks
def test_every_block_in_the_docs_has_a_maker_and_every_maker_its_one_block():
    names = [name for _, name, _ in find_blocks(ROOT)]
    assert sorted(names) == sorted(set(names)), "a generated block appears twice"
    assert set(names) == set(BLOCKS), (
        f"without a block in the docs: {sorted(set(BLOCKS) - set(names))}")


@pytest.mark.subprocess
def test_the_blocks_that_run_no_fmu_are_up_to_date():
    stale = stale_blocks(ROOT, runs=False)
    assert not stale, _stale_report(stale)


def test_each_block_names_its_command_just_before_it():
    for path in doc_files(ROOT):
        text = path.read_text(encoding="utf-8")
        for match in re.finditer(r"<!-- ([a-z0-9-]+):begin -->\n(.*?)<!-- ", text, re.S):
            before = text[max(0, match.start() - 700):match.start()] + match.group(2)
            command = BLOCKS[match.group(1)].command
            assert command in before.replace("\n", " "), (
                f"{path.relative_to(ROOT)}: name `{command}` beside the block "
                f"'{match.group(1)}'")


@pytest.mark.subprocess
def test_mr_cosim_docs_says_which_block_is_stale_and_what_to_run(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text("# x\n\nFrom `mr-cosim modes`:\n\n"
                                        "<!-- modes:begin -->\n| old |\n<!-- modes:end -->\n")
    cmd = [sys.executable, "-m", "cosim.cli", "docs", "--root", str(tmp_path), "--no-runs"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert ("README.md: the block 'modes' is not what mr-cosim modes gives now; run: "
            "mr-cosim docs --write --block modes") in proc.stdout
    proc = subprocess.run(cmd + ["--write"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "README.md").read_text()
    assert "| old |" not in text and "| heave | 1.155 | 1.15 |" in text  # the paper: 1.15 Hz
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "up to date" in proc.stdout
    (tmp_path / "README.md").write_text("<!-- nothing:begin -->\n<!-- nothing:end -->\n")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "unknown generated block 'nothing'" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.fmu
@pytest.mark.slow
def test_the_evidence_and_convergence_tables_are_what_compare_gives_now(fmu_dir, system_ssp):
    """The two long studies of docs/results.md at their documented size (about 50 s), and
    the claims the page makes about them."""
    lines = []
    sources = Sources(ROOT, fmus=system_ssp.parent, log=lines.append)
    stale = stale_blocks(ROOT, names=["compare-evidence", "convergence"], sources=sources)
    assert not stale, _stale_report(stale)
    # mr-cosim docs says each stage as it starts and ends (before: nothing for minutes)
    assert [line.split(" done in ")[0] for line in lines] == [
        "docs: mr-cosim compare --evidence (one change at a time, 3 seeds each) ...",
        "docs: evidence",
        "docs: mr-cosim compare --convergence --convergence-duration 20 ...",
        "docs: convergence"], lines
    variants = dict(sources.evidence())
    labels = list(variants)
    shipped, ideal, independent = (variants[labels[i]] for i in range(3))
    soft_ideal = variants[labels[-1]]

    def reduction(result):
        return result.reduction("combined")["body_acc_rms"]["mean"]
    # combined beats skyhook on the same road in every variant
    for label, result in variants.items():
        assert result.paired()["body_acc_rms"]["mean"] < 0, label
    assert reduction(ideal) > reduction(shipped)  # the observer costs
    assert reduction(soft_ideal) > 0  # softer off-state and ideal signals beat passive
    # the passive car on independent tracks is rougher than on the delayed ones, closer to
    # the paper's passive value
    from cosim.studies.compare import PAPER
    passive = {k: v.stats("passive")["body_acc_rms"]["mean"]
               for k, v in (("delayed", shipped), ("independent", independent))}
    paper = PAPER["passive"]["body_acc_rms"]
    assert abs(passive["independent"] - paper) < abs(passive["delayed"] - paper)
    # the 1 % bar of test_reference_agreement at the default step
    row = next(r for r in sources.convergence()["steps"] if r["step"] == 0.001)
    assert all(abs(row[f"{m}_rel_error"]) < 0.01
               for m in ("body_acc_rms", "pitch_acc_rms", "roll_acc_rms"))


@pytest.mark.fmu
@pytest.mark.libcosim
@pytest.mark.subprocess
def test_the_libcosim_example_prints_what_the_docs_show(fmu_dir):
    pytest.importorskip("libcosimpy")
    from cosim.build.python_fmus import build_road_system
    build_road_system(fmu_dir, log=lambda *_: None)
    stale = stale_blocks(ROOT, names=["libcosim-output"], sources=Sources(ROOT, fmus=fmu_dir))
    assert not stale, _stale_report(stale)


# ------------------------------------------------------------------------- links and text
def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(path: Path) -> set:
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6} (.+)$", text, flags=re.M)}


def _links(path: Path):
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    return re.findall(r"\]\(([^)\s]+)\)", text)


def test_every_link_resolves_inside_the_repository():
    for path in doc_files(ROOT):
        where = path.relative_to(ROOT)
        for link in _links(path):
            if re.match(r"https?://", link):
                continue
            target, _, anchor = link.partition("#")
            resolved = (path.parent / target).resolve() if target else path
            assert ROOT in resolved.parents or resolved == ROOT, (
                f"{where}: {link} leaves the repository")
            assert resolved.is_file(), f"{where}: {link}: no such file"
            if anchor:
                assert anchor in _anchors(resolved), f"{where}: {link}: no such heading"


def test_no_machine_path_issue_number_or_file_outside_the_repository():
    for path in doc_files(ROOT):
        text = path.read_text(encoding="utf-8")
        for pattern in (r"/work/", r"/home/", r"/tmp/", r"(?i)\bissue \d+", r"FMI-NOTES",
                        r"\.\./shared", r"paper\.md"):
            found = re.search(pattern, text)
            assert not found, f"{path.relative_to(ROOT)}: {found.group(0)!r}"


def test_the_readme_is_short():
    lines = README.read_text(encoding="utf-8").count("\n")
    assert lines <= 250, f"README.md has {lines} lines; move detail into docs/"


# ------------------------------------------------------------------- map and commands
def _folder_map() -> list:
    """``[(entry, its text)]`` of the README's folder map (continuation lines included)."""
    text = README.read_text(encoding="utf-8")
    block = text.split("## Folder map", 1)[1].split("```", 2)[1]
    entries = []
    for line in block.splitlines()[1:]:
        if not line.strip():
            continue
        if line.startswith(" "):
            entries[-1][1] += " " + line.strip()
        else:
            head, _, rest = line.partition(" ")
            entries.append([head, rest.strip()])
    return entries


def test_the_folder_map_is_the_layer_map():
    """At most 25 lines, naming every package of src/ and every module and package at the
    top of cosim/ (each package's own table, checked by tests/unit/test_layers.py, names
    its modules)."""
    entries = [entry for entry, _ in _folder_map()]
    assert len(entries) <= 25, f"the folder map has {len(entries)} lines"
    wanted = [f"src/{p.name}/" for p in sorted((ROOT / "src").iterdir())
              if (p / "__init__.py").exists()]
    wanted += [f"cosim/{p.name}" + ("/" if p.is_dir() else "")
               for p in sorted((ROOT / "cosim").iterdir())
               if p.suffix == ".py" or (p / "__init__.py").exists()]
    missing = [w for w in wanted if w not in entries]
    assert not missing, f"add to the README's folder map: {missing}"


def test_the_commands_table_has_every_subcommand():
    from cosim.cli.main import make_parser
    parser = make_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    text = README.read_text(encoding="utf-8").split("## Commands", 1)[1].split("\n## ", 1)[0]
    missing = [name for name in sub.choices if f"| `mr-cosim {name}" not in text]
    assert not missing, f"add to the README's commands table: {missing}"
