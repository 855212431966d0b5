"""Write docs/error-catalogue.md from the bad-input catalogue in tests/bad_inputs.py.

Run: ``python docs/gen_error_catalogue.py`` (the test suite checks the page is up to date).
"""

from __future__ import annotations

import os
import sys
import tempfile
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))


def render() -> str:
    from bad_inputs import cases

    rows = []
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for c in cases(tmp):
            try:
                c.run()
                msg, kind = "(no error raised!)", "-"
            except Exception as exc:  # noqa: BLE001 - we record what is raised
                msg = str(exc).replace(tmp, "<dir>")
                kind = type(exc).__name__
            rows.append(f"| `{c.id}` | {c.input} | `{kind}` | {msg.replace('|', '/')} |")
    head = ("# Catalogue of bad input\n\n"
            "Every input below is rejected before any solver runs, with an exception derived from\n"
            "`ocp.OcpError` and a message that names the problem, the quantity and the fix. The table is\n"
            "generated from `tests/bad_inputs.py` by `python docs/gen_error_catalogue.py`; the tests run\n"
            "the same cases (with a backend that fails if it is ever called).\n\n"
            "| id | input | error | message |\n|---|---|---|---|\n")
    return head + "\n".join(rows) + "\n"


if __name__ == "__main__":
    from ocp.files import write_text_atomic

    page = render()              # the whole page first: a case that raises leaves the old page as it was
    write_text_atomic(os.path.join(HERE, "error-catalogue.md"), page)
    print(f"wrote docs/error-catalogue.md ({page.count(chr(10))} lines)")
