"""`lejon eval`: the evaluation maths against hand-computed cases, the 2006 report's table layout, the JSON
keys and the plots of the command at a tiny size."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lejon_bus.profile import load_profile
from schemas.common import Pose
from services.cli.eval import parse_powers, parse_sizes
from services.cli.main import main
from services.evaluation import report as eval_report
from services.evaluation.plot import pooled, trimmed
from services.evaluation.run import Errors, Row, pose_errors, summarise

TINY = ["eval", "--runs", "2", "--powers", "7", "--figures", "rotate", "--sizes", "90"]
TINY += ["--controllers", "lejon,lejon2006"]
POSE_KEYS = {"x_cm", "y_cm", "theta_deg"}
ERROR_KEYS = {"position_cm", "heading_deg", "along_cm", "lateral_cm"}
ROW_KEYS = {
    "controller",
    "figure",
    "size",
    "power",
    "runs",
    "target",
    "truth",
    "odometry",
    "truth_error",
    "odometry_error",
    "control_error",
    "truth_error_sd",
    "odometry_error_sd",
    "control_error_sd",
    "time_s",
    "corrections",
}


def test_that_pose_errors_split_along_and_across_the_commanded_end_heading() -> None:
    # Commanded end heading 90°: along is +y, lateral (to the left of the heading) is −x.
    e = pose_errors(np.array([[1.0, 3.0, 92.0]]), np.array([[0.0, 0.0, 90.0]]), np.array([90.0]))
    assert e[0] == pytest.approx([math.sqrt(10.0), 2.0, 3.0, -1.0])
    # Heading 0°: along is x, lateral is y; the heading error keeps its sign.
    e = pose_errors(np.array([[13.0, -4.0, -5.0]]), np.array([[10.0, 0.0, 0.0]]), np.array([0.0]))
    assert e[0] == pytest.approx([5.0, -5.0, 3.0, -4.0])
    # Heading 180°: a robot short of its target (x larger than the target's) is ahead along.
    e = pose_errors(np.array([[-98.0, 1.0, 180.0]]), np.array([[-100.0, 0.0, 180.0]]), np.array([180.0]))
    assert e[0] == pytest.approx([math.sqrt(5.0), 0.0, -2.0, -1.0])


finite = st.floats(-500.0, 500.0, allow_nan=False)


@given(finite, finite, finite, finite, st.floats(-720.0, 720.0), st.floats(-180.0, 180.0))
def test_that_along_and_lateral_split_the_position_error_and_turn_with_the_frame(
    x: float, y: float, rx: float, ry: float, heading: float, turn: float
) -> None:
    e = pose_errors(np.array([[x, y, 0.0]]), np.array([[rx, ry, 0.0]]), np.array([heading]))[0]
    assert math.hypot(e[2], e[3]) == pytest.approx(e[0], abs=1e-9)
    c, s = math.cos(math.radians(turn)), math.sin(math.radians(turn))
    turned = pose_errors(
        np.array([[c * x - s * y, s * x + c * y, 0.0]]),
        np.array([[c * rx - s * ry, s * rx + c * ry, 0.0]]),
        np.array([heading + turn]),
    )[0]
    assert turned == pytest.approx(e, abs=1e-6)


def test_that_summarise_takes_the_means_and_sds_of_the_absolute_values() -> None:
    mean, sd = summarise(np.array([[1.0, -2.0, 3.0, -4.0], [-3.0, 2.0, 1.0, 0.0]]))
    assert mean == Errors(2.0, 2.0, 2.0, 2.0)
    assert sd == Errors(1.0, 0.0, 1.0, 2.0)


def row(
    controller: str = "lejon",
    size: float = 90.0,
    power: int = 7,
    truth: float = 0.75,
    floor: float = 0.5,
    time_s: float = 1.2,
) -> Row:
    return Row(
        controller,  # type: ignore[arg-type]
        "rotate",
        size,
        power,
        20,
        Pose(0.0, 0.0, size),
        Pose(1.0, -0.2, size + 2.5),
        Pose(0.5, 0.0, size),
        Errors(truth, 2.5, 0.5, 0.25),
        Errors(floor, 2.5, 0.25, 0.5),
        Errors(0.5, 0.0, 0.5, 0.0),
        Errors(0.1, 0.2, 0.3, 0.4),
        Errors(0.1, 0.2, 0.3, 0.4),
        Errors(0.1, 0.2, 0.3, 0.4),
        time_s,
        0.5,
    )


HEADER = (
    "controller  P |     M x     M y     M θ |     B x     B y     B θ | truth cm      ° | "
    "odometry cm      ° | control cm      ° | time s moves"
)


def test_that_the_text_follows_the_seeds_layout_one_line_per_controller_and_power() -> None:
    rows = [row("lejon2006", power=2), row(size=180.0), row(), row(power=2)]
    assert eval_report.tables(rows) == [
        "ROTATE 90° — target x 0.0 cm, y 0.0 cm, θ 90.0°; 20 runs per line",
        HEADER,
        "lejon       2 |     1.0    -0.2    92.5 |     0.5     0.0    90.0 |     0.75   2.50 | "
        "       0.50   2.50 |       0.50   0.00 |    1.2  0.50",
        "lejon       7 |     1.0    -0.2    92.5 |     0.5     0.0    90.0 |     0.75   2.50 | "
        "       0.50   2.50 |       0.50   0.00 |    1.2  0.50",
        "lejon2006   2 |     1.0    -0.2    92.5 |     0.5     0.0    90.0 |     0.75   2.50 | "
        "       0.50   2.50 |       0.50   0.00 |    1.2  0.50",
        "",
        "ROTATE 180° — target x 0.0 cm, y 0.0 cm, θ 180.0°; 20 runs per line",
        HEADER,
        "lejon       7 |     1.0    -0.2   182.5 |     0.5     0.0   180.0 |     0.75   2.50 | "
        "       0.50   2.50 |       0.50   0.00 |    1.2  0.50",
        "",
    ]


def test_that_the_summary_averages_the_cells_of_each_controller_and_figure() -> None:
    lines = eval_report.summary_lines([row(truth=0.25, time_s=1.0), row(size=180.0, truth=0.75, time_s=2.0)])
    assert lines[2:] == [
        "lejon      rotate        2 |     0.50   2.50     0.50 |        0.50   2.50 |       0.50   0.00 | "
        "   1.5  0.50"
    ]


def test_that_the_markdown_sets_the_baseline_beside_ours_with_the_ratio_and_the_floor() -> None:
    text = eval_report.markdown(
        [row(truth=1.0, floor=0.75), row("lejon2006", truth=4.0, time_s=0.8)], "lejon eval"
    )
    lines = text.splitlines()
    head = (
        "| figure | truth error | `lejon` | `lejon2006` | `lejon2006` / `lejon` | odometry floor (`lejon`) |"
    )
    assert lines[2] == head
    assert "| rotate | position cm | 1.00 | 4.00 | 4.00 | 0.75 |" in lines
    assert "| rotate | time s | 1.20 | 0.80 | 0.67 |  |" in lines


def test_that_powers_take_a_range_or_a_list_within_the_profile() -> None:
    didi = load_profile("didi")
    assert parse_powers("2-4,7", didi) == [2, 3, 4, 7]
    assert parse_powers(None, didi) is None
    assert parse_sizes(["90", "translate=50,100"], ["rotate", "translate", "course"]) == {
        "rotate": [90.0],
        "translate": [50.0, 100.0],
    }


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--powers", "8"], "powers"),
        (["--powers", "5-2"], "powers"),
        (["--powers", "two"], "powers"),
        (["--controllers", "lejon,pid"], "controllers"),
        (["--figures", "spiral"], "figures"),
        (["--sizes", "nan"], "sizes"),
        (["--sizes", "course=1"], "sizes"),
        (["--runs", "0"], "runs"),
        (["--seed", "-1"], "seed"),
        (["--profile", "no-such-robot"], "profile"),
    ],
)
def test_that_bad_values_exit_2_naming_the_option(
    args: list[str], option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["eval", *args]) == 2
    assert capsys.readouterr().err.startswith(f"lejon: invalid {option}: ")


def test_that_the_json_has_every_key_of_the_issue(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*TINY, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"rows", "summary", "profile", "runs", "seed", "correct", "seconds"}
    assert (doc["profile"], doc["runs"], doc["seed"], doc["correct"]) == ("didi", 2, 0, True)
    assert [(r["controller"], r["figure"], r["size"], r["power"]) for r in doc["rows"]] == [
        ("lejon", "rotate", 90.0, 7),
        ("lejon2006", "rotate", 90.0, 7),
    ]
    for r in doc["rows"]:
        assert set(r) == ROW_KEYS
        assert r["runs"] == 2
        assert r["target"] == {"x_cm": 0.0, "y_cm": 0.0, "theta_deg": 90.0}
        assert all(set(r[k]) == POSE_KEYS for k in ("target", "truth", "odometry"))
        assert all(set(r[k]) == ERROR_KEYS for k in ROW_KEYS if k.endswith(("_error", "_sd")))
        assert r["time_s"] > 0.0
    assert [s["controller"] for s in doc["summary"]] == ["lejon", "lejon2006"]


def test_that_the_text_prints_the_tables_the_summary_and_the_time(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(TINY) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("ROTATE 90° — target x 0.0 cm, y 0.0 cm, θ 90.0°; 2 runs per line")
    assert lines[1] == HEADER
    assert [line.split()[:2] for line in lines[2:4]] == [["lejon", "7"], ["lejon2006", "7"]]
    assert lines[-1].startswith("evaluated in ") and lines[-1].endswith(" s")


def test_that_plot_writes_the_pngs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*TINY, "--plot", str(tmp_path / "plots")]) == 0
    written = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert written == ["errors-rotate.png", "tracks-rotate.png"]
    for name in written:
        assert (tmp_path / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"plot: {tmp_path / 'plots' / 'errors-rotate.png'}" in capsys.readouterr().out


def test_that_the_plot_pools_the_spread_of_the_power_levels() -> None:
    rows = [row(truth=1.0), row(power=2, truth=3.0)]
    mean, sd = pooled(rows, lambda r: r.truth_error.position_cm, lambda r: r.truth_error_sd.position_cm)
    assert (mean, sd) == pytest.approx((2.0, math.sqrt(0.01 + 1.0)))


def test_that_a_track_ends_at_the_robots_last_move() -> None:
    truth = [Pose(), Pose(1.0), Pose(2.0), Pose(2.0), Pose(2.0)]
    odometry = [Pose(), Pose(1.0), Pose(2.1), Pose(4.2), Pose(4.2)]
    assert trimmed(truth, odometry) == (truth[:3], odometry[:3])


def test_that_the_docs_show_the_header_and_every_json_key() -> None:
    page = (Path(__file__).resolve().parents[2] / "docs" / "tools" / "eval.md").read_text(encoding="utf-8")
    assert HEADER in page.splitlines()
    assert "<!-- eval: results -->" in page
    assert [k for k in sorted(ROW_KEYS | ERROR_KEYS | POSE_KEYS) if f"`{k}`" not in page] == []


def test_that_markdown_names_the_command_that_reproduces_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*TINY, "--markdown"]) == 0
    lines = capsys.readouterr().out.splitlines()
    command = (
        "lejon eval --controllers lejon,lejon2006 --figures rotate --sizes 90 --powers 7 --runs 2 --markdown"
    )
    assert lines[0].startswith(f"`{command}` — ")
    assert [line.split(" | ")[:2] for line in lines[4:]] == [
        ["| rotate", "position cm"],
        ["| rotate", "along cm"],
        ["| rotate", "heading °"],
        ["| rotate", "time s"],
    ]
