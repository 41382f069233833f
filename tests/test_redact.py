"""Passwords never reach messages: every URL form, and a driver's error text about it."""

from __future__ import annotations

import pytest

from lab.sweep.spec import load_spec
from lab.sweep.study import open_storage
from lab.store.tracking import redact, redact_text
from trainers.errors import UserInputError


@pytest.mark.parametrize("url, shown", [
    ("postgresql://root@127.0.0.1:5432/test?password=SECRET", "postgresql://root@127.0.0.1:5432/test?password=***"),
    ("postgresql://u:SECRET@h:5432/db", "postgresql://u:***@h:5432/db"),
    ("postgresql://u:SE%40CRET@h/db", "postgresql://u:***@h/db"),
    ("postgresql://u:SE@CRET@h/db", "postgresql://u:***@h/db"),
    ("postgresql://u@h/db?sslmode=require&token=SECRET", "postgresql://u@h/db?sslmode=require&token=***"),
    ("sqlite:///data/optuna/optuna.db", "sqlite:///data/optuna/optuna.db"),
])
def test_redact_every_url_form(url, shown):
    assert redact(url) == shown


def test_a_driver_message_loses_the_password_and_its_tail_after_an_at():
    url = "postgresql://u:SE@CRET@h/db"
    msg = redact_text('could not translate host name "CRET@h" to address; password SE@CRET', url)
    assert "SE" not in msg.replace("***", "") and "CRET" not in msg


def test_an_unreachable_storage_error_names_no_password():
    spec = load_spec("dyn_coeffs")
    for url in ("postgresql://root@127.0.0.1:1/test?password=SECRET", "postgresql://root:SE@CRET@127.0.0.1:1/test"):
        with pytest.raises(UserInputError) as err:
            open_storage(url, spec)
        assert "SECRET" not in str(err.value) and "CRET" not in str(err.value), str(err.value)
