"""ForEachUntilSuccess tries items in order and stops at the first that works."""

import py_trees
from py_trees.common import Access, Status

from behaviours.loops import ForEachUntilSuccess


class IsEven(py_trees.behaviour.Behaviour):
    def __init__(self):
        super().__init__("is even")
        self.seen = []
        self.board = self.attach_blackboard_client("is even")
        self.board.register_key("/item", access=Access.READ)

    def update(self):
        self.seen.append(self.board.get("/item"))
        return Status.SUCCESS if self.seen[-1] % 2 == 0 else Status.FAILURE


def run(items):
    py_trees.blackboard.Blackboard.set("/items", items)
    child = IsEven()
    loop = ForEachUntilSuccess("each", child, source_key="/items", item_key="/item")
    for _ in range(20):
        loop.tick_once()
        if loop.status != Status.RUNNING:
            break
    return loop, child


def test_stops_at_the_first_item_that_succeeds():
    loop, child = run([1, 3, 4, 5, 6])
    assert loop.status == Status.SUCCESS
    assert child.seen == [1, 3, 4]


def test_fails_once_every_item_failed():
    loop, child = run([1, 3])
    assert loop.status == Status.FAILURE
    assert child.seen == [1, 3]
    assert "tried all 2" in loop.feedback_message


def test_an_empty_list_fails_without_running_the_child():
    loop, child = run([])
    assert loop.status == Status.FAILURE
    assert child.seen == []
    assert "empty" in loop.feedback_message


def test_items_added_while_it_runs_are_tried_too():
    items = [1, 3]
    py_trees.blackboard.Blackboard.set("/items", items)
    child = IsEven()
    loop = ForEachUntilSuccess("each", child, source_key="/items", item_key="/item")
    loop.tick_once()
    items.append(8)  # discovered on the way
    while loop.status == Status.RUNNING:
        loop.tick_once()
    assert loop.status == Status.SUCCESS
    assert child.seen == [1, 3, 8]
