"""benchmarks/solve_switches.py: its variants and its page, on made-up rows."""

from benchmarks.solve_switches import render, variants


def test_variants_flip_each_boolean_once():
    names = [name for name, _changes in variants()]
    assert names[0] == "default"
    assert "refine=False" in names and "model_depth=False" in names
    assert len(names) == len(set(names))


def test_page_gives_the_change_and_the_clip_moved_most():
    rows = [{"case": c, "variant": "default", "mpjpe_mm": 50.0, "pa_mpjpe_mm": 30.0,
             "accel_mm": 5.0} for c in ("a", "b", "c")]
    rows += [{"case": "a", "variant": "refine=False", "mpjpe_mm": 80.0, "pa_mpjpe_mm": 40.0,
              "accel_mm": 5.0},
             {"case": "b", "variant": "refine=False", "mpjpe_mm": 50.0, "pa_mpjpe_mm": 30.0,
              "accel_mm": 5.0},
             {"case": "c", "variant": "refine=False", "mpjpe_mm": 47.0, "pa_mpjpe_mm": 30.0,
              "accel_mm": 5.0}]
    page = "\n".join(render(rows))
    line = next(x for x in page.splitlines() if x.startswith("| refine=False |"))
    # mean 59.0, change +9.0; one clip better, one worse; without a: -1.5
    assert "| 59.0 | +9.0 |" in line
    assert "| 1 / 1 |" in line
    assert "-1.5 (without a, +30.0)" in line
    assert "| a | 50.0 | 80.0 |" in page
