"""The report's engineering units (twin.report.display_unit): each scale against its SI conversion."""
import pytest

from milltwin.twin.report import _num, display_unit


@pytest.mark.parametrize("name, magnitude, expected", [
    ("net_power_W", 3.7e6, ("net power", 1e-6, "MW")),
    ("net_power_W", 42.0, ("net power", 1.0, "W")),
    ("mill_weight_kg", 4.2e5, ("mill weight", 1e-3, "t")),
    ("wear_volume_rate_m3_s", 1e-8, ("wear volume rate", 3.6e9, "cm³/h")),      # 1 m³/s = 3.6e9 cm³/h
    ("throughput_kg_s", 80.0, ("throughput", 3.6, "t/h")),                     # 1 kg/s = 3.6 t/h
    ("operating_h", 8134.0, ("operating", 1 / 24, "days")),
    ("cost_per_t", 0.6, ("cost", 1.0, "EUR/t")),
    ("liner_state_rate_per_h", 1e-5, ("liner state rate", 1.0, "1/h")),
    ("energy_cost", 1.6e6, ("energy cost", 1e-3, "kEUR")),
    ("speed [% of critical]", 74.7, ("speed [% of critical]", 1.0, "")),        # a label with its own unit
])
def test_display_units(name, magnitude, expected):
    label, factor, unit = display_unit(name, magnitude, "EUR")
    assert (label, unit) == (expected[0], expected[2])
    assert factor == pytest.approx(expected[1], rel=1e-15)


def test_numbers_keep_four_significant_figures_and_no_exponent_in_the_usual_range():
    assert _num(3.774) == "3.774" and _num(0.001234) == "0.001234" and _num(14221.4) == "14,221"
    assert _num(1.363e6) == "1.363×10<sup>6</sup>" and _num(2.5e-7) == "2.5×10<sup>-7</sup>"


def test_a_site_template_restyles_the_report(tmp_path):
    """[outputs] report_template: the report is rendered from the site's jinja2 file (here the default with
    a site banner and another colour), with the same content; a missing template is refused by name."""
    from pathlib import Path

    from milltwin.millbase.errors import InputError
    from milltwin.twin.report import TEMPLATE
    from milltwin.twin.runner import run
    from milltwin.twin.scenario import Scenario

    scen = Path(__file__).resolve().parents[2] / "scenarios" / "lab_ball_mill_305_advisory.toml"
    site = tmp_path / "site.html.j2"
    site.write_text(TEMPLATE.read_text().replace("<body>", "<body><div class='banner'>Plant 7 - grinding</div>")
                    .replace("color:#222", "color:#003366"))
    sc = Scenario.from_toml(scen, overrides={"outputs.report_template": str(site)})
    run(sc, tmp_path / "out")
    html = (tmp_path / "out" / "report.html").read_text()
    assert "Plant 7 - grinding" in html and "color:#003366" in html and "Recommended speed" in html
    with pytest.raises(InputError, match="outputs.report_template"):
        Scenario.from_toml(scen, overrides={"outputs.report_template": str(tmp_path / "none.j2")})
