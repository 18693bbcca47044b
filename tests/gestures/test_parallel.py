"""Work on threads gives the serial answer, in order; a failure anywhere is the caller's."""

import numpy as np
import pytest

from narrob_agent.gestures.parallel import each, idle_processors


def test_each_keeps_the_order_and_the_answers_on_any_number_of_threads():
    items = list(range(40))
    want = [float(np.sqrt(np.arange(5000) * i).sum()) for i in items]
    for threads in (1, 2, 4):
        assert each(items, lambda i: float(np.sqrt(np.arange(5000) * i).sum()), threads) == want
    assert 1 <= idle_processors() <= 4


def test_a_declined_item_or_an_error_in_a_thread_reaches_the_caller():
    assert each(list(range(20)), lambda i: None if i == 13 else i, 3) is None

    def boom(i):
        if i == 7:
            raise ValueError("item 7")
        return i

    with pytest.raises(ValueError, match="item 7"):
        each(list(range(20)), boom, 3)
