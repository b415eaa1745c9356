"""Messages that point at the mistake and say what to write: a missing number blamed on its attribute
(not on the next line), a requirement ID without its colon, an unknown noun with no close match
listing what the domain knows, and no one-letter "did you mean"."""

from __future__ import annotations

from typer.testing import CliRunner

from amarlc.cli import app

DOMAIN = 'domain "d"\nlocations a b\ncost battery\nagent type robot\nagent r1: robot at a\n'


def _explain(tmp_path, domain_tail: str, requirements: str):
    (tmp_path / "d.domain").write_text(DOMAIN + domain_tail)
    (tmp_path / "m.req").write_text('mission "m" uses "d.domain"\n'
                                    "G1: Every location shall be visited at least once.\n" + requirements)
    result = CliRunner().invoke(app, ["explain", str(tmp_path / "m.req")])
    assert result.exit_code == 2
    return result.output


def test_a_missing_number_is_blamed_on_its_attribute(tmp_path):
    out = _explain(tmp_path, "route a <-> b: battery\nroute b -> a: battery 2\n", "")
    assert "d.domain:6:16: error[E0101]: 'battery' needs a number after it" in out
    assert "keyword" not in out


def test_a_requirement_id_without_its_colon(tmp_path):
    out = _explain(tmp_path, "route a <-> b: battery 1\n", "R1 r1 shall never be at b.\n")
    assert "m.req:3:1: error[E0101]: missing ':' after the requirement ID 'R1'" in out
    assert "write 'R1: r1 shall never be at b.'" in out


def test_the_missing_colon_hint_quotes_the_whole_sentence(tmp_path):
    """The hint is the line to write: the whole sentence, not its first 40 characters; a very long one is cut at a
    word boundary and says so."""
    sentence = "Every location shall be visited at least once by some robot before the end."
    out = _explain(tmp_path, "route a <-> b: battery 1\n", f"G2 {sentence}\n")
    assert f"write 'G2: {sentence}'" in out
    long = "r1 shall never be at b " + "and r1 shall never be at b " * 6 + "at all."
    out = _explain(tmp_path, "route a <-> b: battery 1\n", f"R2 {long}\n")
    hint = out.split("write 'R2: ", 1)[1].split("'", 1)[0]
    assert hint.endswith(" ...") and long.startswith(hint[:-4]) and long[len(hint) - 4] == " "


def test_an_unknown_noun_with_no_close_match_lists_the_known_ones(tmp_path):
    out = _explain(tmp_path, "zone hot: b\nroute a <-> b: battery 1\n", "S1: No robot shall ever be in the kitchen.\n")
    assert "'kitchen' is not a location" in out
    assert "known locations: a, b; zones: hot zone" in out


def test_no_one_letter_did_you_mean_for_one_letter_names():
    from amarlc.diagnostics import did_you_mean

    assert did_you_mean("x", ["a", "b"]) is None
    assert did_you_mean("r9", ["r0", "r1"]) == "did you mean 'r0'?"


def test_grid_map_errors_quote_the_line_with_a_caret(tmp_path):
    (tmp_path / "d.domain").write_text(DOMAIN.replace("locations a b", "locations S A") .replace("at a", "at S")
                                       + 'routes from map "g.map" per step battery 1\n')
    (tmp_path / "g.map").write_text('legend\n  "x" door risk\nmap\n#####\n#S.x.A#\n#####\n')
    (tmp_path / "m.req").write_text('mission "m" uses "d.domain"\nG1: Every location shall be visited at least once.\n')
    out = CliRunner().invoke(app, ["explain", str(tmp_path / "m.req")]).output
    assert "g.map:2:12: error[E0101]: 'risk' needs a number after it" in out
    assert '   2 |   "x" door risk\n     |            ^^^^' in out
    assert "for example 'risk 0.1'" in out
    (tmp_path / "g.map").write_text('legend\n  "x" door risk 0.1\nmap\n#####\n#S?xA#\n#####\n')
    out = CliRunner().invoke(app, ["explain", str(tmp_path / "m.req")]).output
    assert "g.map:5:3: error[E0301]: unknown map symbol '?'" in out and "   5 | #S?xA#\n     |   ^" in out


def test_a_wording_the_grammar_does_not_take_gets_template_sentences(tmp_path):
    out = _explain(tmp_path, "route a <-> b: battery 1\n", "R1: Robots should stay away from b at all times.\n")
    assert "m.req:3:19: error[E0101]: unexpected 'stay'" in out
    assert "hint: requirements read like 'r1 shall never be at b.'" in out
