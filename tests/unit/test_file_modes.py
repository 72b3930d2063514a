"""Files are written with the user's umask (issue 26, item 6): what mr-cosim writes whole
(through a temporary file and a rename) gets the mode ``open()`` gives a new file, not
mkstemp's private 0600. Before: a sweep's results.csv was -rw------- under umask 022."""
import os
import stat

import pytest


@pytest.fixture(params=[0o022, 0o027, 0o002], ids=["022", "027", "002"])
def umask(request):
    saved = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(saved)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def _opened(folder) -> int:
    """The mode plain open() gives a new file here: the reference."""
    ref = folder / "made-by-open"
    with open(ref, "w"):
        pass
    return _mode(ref)


def test_the_mode_is_what_open_gives(tmp_path, umask):
    from cosim.engine.lifecycle import new_file_mode
    assert new_file_mode() == _opened(tmp_path) == 0o666 & ~umask


def test_write_whole_and_the_cache_follow_the_umask(tmp_path, umask):
    from cosim.engine.lifecycle import write_whole
    from cosim.runs.cache import Cache
    want = _opened(tmp_path)
    assert _mode(write_whole(tmp_path / "summary.json", "{}")) == want
    put = Cache(tmp_path / "sweep").put({"key": "abc", "status": "ok", "metrics": {}})
    assert _mode(put) == want


def test_a_sweeps_results_table_follows_the_umask(tmp_path, umask):
    from cosim.studies.sweep.output import read_table, write_table
    want = _opened(tmp_path)
    paths = write_table([{"key": "k", "status": "ok", "a": 1.5}], tmp_path / "out",
                        ["key", "status", "a"])
    assert {name: _mode(p) for name, p in paths.items()} == {name: want for name in paths}
    assert read_table(paths["csv"]) == [{"key": "k", "status": "ok", "a": 1.5}]
    # nothing but the table is left in the folder (no temporary file)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        p.name for p in paths.values())


def test_an_error_leaves_the_file_as_it_was(tmp_path):
    from cosim.engine.lifecycle import replaced_whole
    path = tmp_path / "table.csv"
    path.write_text("before")
    with pytest.raises(ZeroDivisionError):
        with replaced_whole(path) as f:
            f.write("half")
            1 / 0
    assert path.read_text() == "before" and [p.name for p in tmp_path.iterdir()] == [path.name]
