"""The parameter reference docs/parameters.md (the README links to it) is generated from the schema
and current."""

from autopilot.params import docs as params_doc


def test_parameter_reference_is_not_stale():
    assert params_doc.main(["--check"]) == 0, "run: python -m autopilot.params.docs"


def test_every_parameter_appears_in_the_table():
    from autopilot.params.store import load_schema

    tbl = params_doc.table()
    for name in load_schema():
        assert f"`{name}`" in tbl
