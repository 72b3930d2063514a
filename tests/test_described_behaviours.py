"""Every behaviour docs/results.md and docs/faults.md describe is exercised by a test
(issue 26, item 7).

`BEHAVIOURS` is the list, kept here by hand from the two pages: for each behaviour, the
page, the part of the page it is in (a bold lead of a bullet of faults.md, a heading of
results.md), words of the page that say it, and the test that exercises it
(``path::function``). The tests below hold the list to both sides:

- to the docs: each behaviour's words are still on its page, in its part; and every part of
  the two pages (each bold-led bullet of faults.md, each section of results.md) has at least
  one behaviour, so that a part added to a page without a test fails here;
- to the tests: each named test function exists in its file (a renamed or removed test
  fails here).

When this fails: a sentence changed (update its words here, or the test if the behaviour
changed), a part was added (add its behaviour and the test that exercises it), or a test
was renamed (name the new one).
"""
import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS, FAULTS = "docs/results.md", "docs/faults.md"

#: (page, part, words of the page, the test that exercises it)
BEHAVIOURS = [
    # ------------------------------------------------------------------ docs/faults.md
    (FAULTS, "Ctrl-C and SIGTERM", "`timeseries.csv` ends at a whole row",
     "tests/faults/test_signals.py::test_a_signal_at_a_random_moment_stops_the_run_cleanly_20_times"),
    (FAULTS, "Ctrl-C and SIGTERM", "`summary.json` says `\"status\": \"interrupted\"` with "
     "`time_reached`",
     "tests/faults/test_signals.py::test_a_signal_at_a_random_moment_stops_the_run_cleanly_20_times"),
    (FAULTS, "Ctrl-C and SIGTERM", "In the Python API the interrupt is a "
     "`cosim.errors.Interrupted`, a `KeyboardInterrupt`",
     "tests/faults/test_signals.py::test_in_the_api_the_interrupt_is_a_keyboard_interrupt_with_the_result"),
    (FAULTS, "Ctrl-C and SIGTERM", "stop `run`, `compare`, `sweep`, `validate` and "
     "`export-system` cleanly",
     "tests/faults/test_signals.py::test_other_commands_stop_cleanly_too"),
    (FAULTS, "Signals from the first instant", "130 or 143, no traceback",
     "tests/faults/test_signals.py::test_a_signal_in_the_first_second_stops_every_command_60_times"),
    (FAULTS, "Leftovers of `kill -9`", "the next start removes those whose process no longer "
     "lives", "tests/faults/test_run_faults.py::test_leftovers_of_a_killed_process_are_removed_at_the_next_start"),
    (FAULTS, "One command per output folder", "a second command into the same folder is "
     "refused with the first one's command and pid (exit 1)",
     "tests/faults/test_output_folders.py::test_every_command_that_writes_a_folder_is_refused_while_a_run_holds_it"),
    (FAULTS, "One command per output folder", "The lock file is opened without following a "
     "link", "tests/faults/test_output_folders.py::test_the_lock_file_is_never_followed_and_a_non_regular_one_is_refused"),
    (FAULTS, "One command per output folder", "removed by its holder when the command ends",
     "tests/faults/test_output_folders.py::test_the_lock_file_is_removed_when_the_command_ends"),
    (FAULTS, "One command per output folder", "never by a command it refused",
     "tests/faults/test_output_folders.py::test_a_lock_another_process_holds_is_never_removed"),
    (FAULTS, "Nothing computed is lost", "a run refused before it starts leaves "
     "`summary.json` with `\"status\": \"refused\"`",
     "tests/faults/test_output_folders.py::test_a_refused_run_leaves_no_file_of_the_run_before"),
    (FAULTS, "Nothing computed is lost", "says `\"status\": \"diverged\"` and where",
     "tests/faults/test_output_folders.py::test_a_diverging_run_keeps_its_series_and_says_diverged"),
    (FAULTS, "Nothing computed is lost", "The physical range is: finite, and at most "
     "`cosim.engine.results.DIVERGED_MAGNITUDE` (1e12)",
     "tests/faults/test_output_folders.py::test_the_docs_give_the_physical_range_the_code_checks"),
    (FAULTS, "Nothing computed is lost", "an interrupt keeps them, and the message says how "
     "many", "tests/faults/test_output_folders.py::test_an_interrupted_compare_keeps_the_runs_that_finished"),
    (FAULTS, "Nothing computed is lost", "`summary.json` is written whole or not at all",
     "tests/faults/test_output_folders.py::test_a_file_written_whole_is_whole_or_as_it_was"),
    (FAULTS, "Nothing computed is lost", "A disk that fills while the figure is drawn makes "
     "it say `\"status\": \"failed\"`",
     "tests/faults/test_output_folders.py::test_a_figure_that_does_not_fit_makes_the_summary_say_failed"),
    (FAULTS, "Nothing computed is lost", "each with the mode `open()` gives under the user's "
     "umask", "tests/unit/test_file_modes.py::test_a_sweeps_results_table_follows_the_umask"),
    (FAULTS, "Strict parameter types", "an Enumeration an item's name or value",
     "tests/faults/test_inputs.py::test_the_api_takes_an_items_name_or_its_value_for_the_same_run"),
    (FAULTS, "Strict parameter types", "`--set controller.strategy=2.5` gives",
     "tests/faults/test_inputs.py::test_the_cli_refuses_a_wrong_name_and_lists_the_items"),
    (FAULTS, "Strict parameter types", "inside the variable's declared `min`/`max`, checked "
     "before any FMU", "tests/integration/test_master.py::test_a_parameter_outside_its_declared_range_is_refused_before_any_fmu_loads"),
    (FAULTS, "Limits, checked before the work starts", "the compression ratio of large "
     "entries", "tests/faults/test_inputs.py::test_a_zip_bomb_ssp_is_refused_from_its_directory_before_a_byte_is_written"),
    (FAULTS, "Limits, checked before the work starts", "entries that would leave their folder "
     "are refused", "tests/faults/test_inputs.py::test_refused_entry_names_are_named"),
    (FAULTS, "Limits, checked before the work starts", "a run whose recorded rows would not "
     "fit in memory", "tests/faults/test_inputs.py::test_an_in_memory_run_that_would_not_fit_is_refused"),
    (FAULTS, "Operating-system errors", "a file in the way of `--out`",
     "tests/faults/test_run_faults.py::test_an_output_path_that_cannot_be_a_folder_is_one_named_line"),
    (FAULTS, "Operating-system errors", "a read-only folder",
     "tests/faults/test_run_faults.py::test_a_read_only_output_folder_is_named"),
    (FAULTS, "Operating-system errors", "A full disk (tested with a file-size limit) fails the "
     "run with the reason", "tests/faults/test_run_faults.py::test_a_full_disk_fails_the_run_with_the_reason_and_whole_rows"),
    (FAULTS, "JSON is strict", "a number that is not finite is written as `null`",
     "tests/faults/test_inputs.py::test_run_result_summary_is_strict"),
    (FAULTS, "Every size decided before it is spent", "the coherent road's spectral grid",
     "tests/faults/test_sizes.py::test_a_coherent_road_at_a_crawl_is_refused_before_its_grid_is_allocated"),
    (FAULTS, "Every size decided before it is spent", "the runs of a sweep (a product of its "
     "lists, computed before anything is expanded)",
     "tests/faults/test_sizes.py::test_a_sweep_grid_is_counted_as_a_product_before_it_is_expanded"),
    (FAULTS, "Every size decided before it is spent", "a run reads only the rows up to the "
     "time it needs", "tests/faults/test_sizes.py::test_a_road_csv_is_read_only_up_to_the_time_the_run_needs"),
    (FAULTS, "Every size decided before it is spent", "Ctrl-C stops the reading between "
     "blocks", "tests/faults/test_sizes.py::test_ctrl_c_stops_the_reading_of_a_road_csv"),
    (FAULTS, "Every size decided before it is spent", "a device (`/dev/zero`), a pipe or "
     "stdin", "tests/faults/test_sizes.py::test_run_input_refuses_a_device"),
    (FAULTS, "Every size decided before it is spent", "padding with incompressible data does "
     "not hide a bomb", "tests/faults/test_sizes.py::test_a_padded_zip_bomb_is_refused_on_its_total"),
    (FAULTS, "Exit 2 for every bad input", "sweep seeds that are not whole numbers",
     "tests/faults/test_usage.py::test_sweep_seeds_that_are_not_whole_numbers_are_named"),
    (FAULTS, "Exit 2 for every bad input", "a negative `--sample-seed`",
     "tests/faults/test_usage.py::test_sweep_sample_seed_below_zero_is_named"),
    (FAULTS, "Exit 2 for every bad input", "an unknown `--road-class` (before anything is "
     "cached)", "tests/faults/test_usage.py::test_sweep_road_class_is_checked_before_any_run_or_cache"),
    (FAULTS, "Exit 2 for every bad input", "`--throughput 0` and `--repeats 0`",
     "tests/faults/test_usage.py::test_throughput_options_are_checked_before_the_benchmark"),
    (FAULTS, "Exit 2 for every bad input", "a `--scheduler` that is not `[tcp://]host:port`",
     "tests/faults/test_usage.py::test_a_malformed_scheduler_address_is_refused_at_once"),
    (FAULTS, "Exit 2 for every bad input", "`bench` options before its first run",
     "tests/faults/test_usage.py::test_bench_options_are_checked_before_the_first_run"),
    (FAULTS, "Exit 2 for every bad input", "an `--input` table with a text cell",
     "tests/faults/test_usage.py::test_run_input_csv_problems_are_named"),
    (FAULTS, "Exit 2 for every bad input", "an FMU without a binary for this platform",
     "tests/faults/test_usage.py::test_an_fmu_without_a_binary_for_this_platform_is_named_before_any_fmu_loads"),
    (FAULTS, "Exit 2 for every bad input", "with a binary that cannot be loaded",
     "tests/faults/test_usage.py::test_an_fmu_whose_binary_cannot_be_loaded_is_named"),
    (FAULTS, "Exit 2 for every bad input", "an inverse grid whose `c_eq_on` is not above its "
     "`c_eq_off`", "tests/faults/test_usage.py::test_inverse_refuses_c_eq_on_not_above_c_eq_off"),
    (FAULTS, "Exit 2 for every bad input", "`export-system --out` that is not a `.fmu` file",
     "tests/faults/test_usage.py::test_export_system_writes_only_an_fmu_file"),
    (FAULTS, "Exit 2 for every bad input", "a road CSV whose `# speed [m/s]` is not > 0",
     "tests/faults/test_usage.py::test_a_road_csv_with_a_negative_speed_is_refused"),
    (FAULTS, "Exit 2 for every bad input", "a parameter given twice in one `.ssv` (both lines "
     "named)", "tests/faults/test_usage.py::test_a_parameter_given_twice_in_one_ssv_is_refused_with_both_places"),
    (FAULTS, "Exit 2 for every bad input", "road options (`--road-csv`, `--seed`, "
     "`--road-class`, `--road-mode`, `--speed-kmh`) on a system whose road is inside it",
     "tests/faults/test_usage.py::test_road_options_on_a_system_whose_road_is_inside_are_refused"),
    (FAULTS, "Exit 2 for every bad input", "`compare` runs such a system on one seed and says "
     "that every seed is the same road",
     "tests/faults/test_usage.py::test_compare_on_a_system_whose_road_is_inside_takes_one_seed_and_says_so"),
    (FAULTS, "The Python API checks its arguments", "an Integer parameter outside the range "
     "of an `fmi2Integer`", "tests/faults/test_api_arguments.py::test_an_integer_parameter_must_fit_an_fmi2integer"),
    (FAULTS, "The Python API checks its arguments", "a step no longer advances in double "
     "precision", "tests/faults/test_api_arguments.py::test_the_bound_on_t0_is_where_a_step_stops_advancing"),
    (FAULTS, "The Python API checks its arguments", "with the command line's messages",
     "tests/faults/test_api_arguments.py::test_the_api_and_the_cli_say_the_same"),
    (FAULTS, "Paths of any characters.", "works for both twins, in `run` and `validate`",
     "tests/faults/test_paths.py::test_a_run_works_in_folders_with_any_characters"),
    (FAULTS, "Paths of any characters.", "a path that itself holds `%20` is refused by name",
     "tests/faults/test_paths.py::test_a_folder_pythonfmu_cannot_read_is_refused_by_name"),
    (FAULTS, "The sweep cache proves its records.", "anything else is named and computed "
     "again", "tests/faults/test_sweep_faults.py::test_cache_files_that_are_not_records_are_named_and_computed_again"),
    (FAULTS, "The twins agree at the edges.", "the reason is logged at initialisation and the "
     "first step is refused with it",
     "tests/integration/test_twins_edges.py::test_both_twins_give_the_same_answer"),
    (FAULTS, "Exit codes", "0 done, 1 the work failed (an FMU failed, the disk filled, the "
     "output folder is in use), 2 bad input",
     "tests/unit/test_cli.py::test_the_top_level_parser_names_the_exit_codes"),
    # ------------------------------------------------------------------ docs/results.md
    (RESULTS, "The paper's experiment, reproduced", "mr-cosim compare --seeds 5 --evidence "
     "--convergence --convergence-duration 20 --out results/compare",
     "tests/test_readme.py::test_main_job_commands_of_the_readme_run"),
    (RESULTS, "The paper's experiment, reproduced", "mr-cosim compare --seeds 5",
     "tests/integration/test_compare.py::test_statistics_are_over_seeds_and_paired_on_the_same_road"),
    (RESULTS, "Why our numbers differ: one change at a time", "one change at a time, from "
     "`mr-cosim compare --evidence`",
     "tests/test_docs.py::test_the_evidence_and_convergence_tables_are_what_compare_gives_now"),
    (RESULTS, "Co-simulation against the monolithic reference", "integrates the same coupled "
     "system with scipy's `solve_ivp`",
     "tests/integration/test_reference_agreement.py::test_the_error_shrinks_with_the_step"),
    (RESULTS, "The paper's typos", "As `mr-cosim compare` lists them in its report",
     "tests/integration/test_compare.py::test_report_has_table_figures_and_errata"),
    (RESULTS, "Sweeps on Dask: `mr-cosim sweep`", "or an existing cluster with "
     "`--scheduler ADDRESS`",
     "tests/integration/test_sweep_cluster.py::test_an_existing_cluster_by_its_address"),
    (RESULTS, "Sweeps on Dask: `mr-cosim sweep`", "without it they refuse with exit 2, naming "
     "it", "tests/unit/test_packaging.py::test_a_command_that_needs_dask_names_the_extra"),
    (RESULTS, "Sweeps on Dask: `mr-cosim sweep`", "A killed sweep continues where it stopped "
     "when the same command runs again",
     "tests/integration/test_sweep_cluster.py::test_a_killed_sweep_resumes_without_recomputing"),
    (RESULTS, "Sweeps on Dask: `mr-cosim sweep`", "is refused before any run, with exit 2, "
     "naming it", "tests/faults/test_usage.py::test_a_sweep_value_outside_its_range_is_refused_before_any_run"),
    (RESULTS, "Sweeps on Dask: `mr-cosim sweep`", "is recorded with its error and the sweep "
     "goes on; `--retry-failed` computes the failed runs again",
     "tests/integration/test_sweep_cluster.py::test_a_failed_run_is_recorded_and_the_others_complete"),
    (RESULTS, "Sweeps on Dask: `mr-cosim sweep`", "Ctrl-C cancels the pending runs and closes "
     "the cluster; no temporary folder is left",
     "tests/integration/test_sweep_cluster.py::test_an_interrupted_sweep_closes_its_cluster_and_continues_later"),
    (RESULTS, "Sweeps on Dask: `mr-cosim sweep`", "Each run is cached as "
     "`DIR/cache/<key>.json`", "tests/unit/test_sweep.py::test_cache_writes_atomically_and_reads_back"),
    (RESULTS, "Sweeps on Dask: `mr-cosim sweep`", "one row per run with key, status, error",
     "tests/unit/test_sweep.py::test_table_columns"),
    (RESULTS, "The paper's \"extensive trials\" for alpha", "with a 95 % bootstrap interval "
     "over the seeds", "tests/unit/test_sweep.py::test_alpha_study_finds_the_optimum_with_an_interval"),
    (RESULTS, "The paper's \"extensive trials\" for alpha", "`alpha_report.md` gives it per "
     "metric", "tests/unit/test_sweep.py::test_alpha_report_is_written"),
    (RESULTS, "Throughput", "prints runs per minute and their ratio",
     "tests/integration/test_sweep_cluster.py::test_throughput_is_runs_per_minute"),
]


def _flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


def _parts(page: str) -> dict:
    """``{part: its text}``: the bold-led bullets of faults.md (each to the next bullet at
    its level or less), the sections (## and ###) of results.md."""
    text = (ROOT / page).read_text(encoding="utf-8")
    starts = list(re.finditer(r"^#{2,3} (.+)$", text, flags=re.M))
    sections = {m.group(1).strip(): text[m.start():(starts[i + 1].start()
                                                    if i + 1 < len(starts) else len(text))]
                for i, m in enumerate(starts)}
    if page == RESULTS:
        return sections
    starts = list(re.finditer(r"^- \*\*(.+?)\*\*", text, flags=re.M))
    ends = [m.start() for m in re.finditer(r"^(- |#)", text, flags=re.M)] + [len(text)]
    bullets = {m.group(1): text[m.start():min(e for e in ends if e > m.start())]
               for m in starts}
    # and the sections of faults.md that say what they say without bold bullets
    return {**bullets, **{h: t for h, t in sections.items() if "\n- **" not in t}}


def _test_functions(path: str) -> set:
    tree = ast.parse((ROOT / path).read_text(encoding="utf-8"))
    return {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)
            and n.name.startswith("test_")}


@pytest.mark.parametrize("page, part, words, test", BEHAVIOURS,
                         ids=[f"{p.split('/')[-1]}:{w[:40]}" for p, _, w, _ in BEHAVIOURS])
def test_each_behaviour_is_still_on_its_page_and_its_test_exists(page, part, words, test):
    parts = _parts(page)
    assert part in parts, f"{page} has no part {part!r} any more; its parts: {list(parts)}"
    assert _flat(words) in _flat(parts[part]), (
        f"{page}, {part!r}, no longer says {words!r}: update the words here, or the test "
        f"{test} if the behaviour changed")
    path, name = test.split("::")
    assert (ROOT / path).is_file(), f"{test}: no file {path}"
    assert name in _test_functions(path), f"{test}: no test function {name} in {path}"


@pytest.mark.parametrize("page", [FAULTS, RESULTS])
def test_every_part_of_the_page_has_a_behaviour_with_a_test(page):
    covered = {part for p, part, _, _ in BEHAVIOURS if p == page}
    missing = [part for part in _parts(page) if part not in covered]
    assert not missing, (f"{page}: no behaviour of {missing} is listed in BEHAVIOURS with the "
                         "test that exercises it")


def test_the_parts_are_found():
    """The reading of the pages itself: faults.md's bullets and results.md's sections."""
    faults, results = _parts(FAULTS), _parts(RESULTS)
    assert "Ctrl-C and SIGTERM" in faults and "The twins agree at the edges." in faults
    assert "Exit 2 for every bad input" in faults and "Exit codes" in faults
    assert "Paths, the sweep cache and the twins at the edges" not in faults  # its bullets
    assert "Sweeps on Dask: `mr-cosim sweep`" in results and "Throughput" in results
    # a part ends where the next begins: the sub-bullets stay with their bullet
    assert "`summary.json` is written whole" in faults["Nothing computed is lost"]
    assert "Strict parameter types" not in faults["Nothing computed is lost"]
