"""Line framing: split and merged reads, CRLF, the per-line cap, end of stream."""

from __future__ import annotations

import pytest

from clamr.framing import LineBuffer, Overlong, TooDeep, Truncated


def drain(buf: LineBuffer) -> list[object]:
    out: list[object] = []
    while (item := buf.next_line()) is not None:
        out.append(bytes(item) if isinstance(item, bytes) else type(item).__name__)
    return out


def test_whole_split_and_merged_reads_give_the_same_lines() -> None:
    data = b"(a)\n(b c)\r\n\n(d)\n"
    whole = LineBuffer()
    whole.feed(data)
    expected = drain(whole)
    assert expected == [b"(a)", b"(b c)", b"", b"(d)"]
    bytewise = LineBuffer()
    got: list[object] = []
    for i in range(len(data)):
        bytewise.feed(data[i : i + 1])
        got += drain(bytewise)
    assert got == expected


def test_overlong_line_is_refused_without_buffering_it_whole() -> None:
    buf = LineBuffer(max_line_bytes=100)
    buf.feed(b"(ok)\n")
    assert drain(buf) == [b"(ok)"]
    events: list[object] = []
    peak = 0
    for _ in range(10_000):  # 1 MB of one line, in 100-byte reads
        buf.feed(b"x" * 100)
        events += drain(buf)
        peak = max(peak, buf.buffered_bytes)
    assert peak <= 200  # never more than the cap plus one read
    buf.feed(b"yyy\n(next)\n")
    events += drain(buf)
    assert events == ["Overlong", b"(next)"]


def test_overlong_line_arriving_in_one_read_with_its_newline() -> None:
    buf = LineBuffer(max_line_bytes=10)
    buf.feed(b"0123456789\n" + b"x" * 11 + b"\n(a)\n")
    items = []
    while (item := buf.next_line()) is not None:
        items.append(item)
    assert items[0] == b"0123456789"  # exactly the cap is fine
    assert isinstance(items[1], Overlong) and items[1].limit == 10 and items[1].seen == 11
    assert items[2] == b"(a)"


def test_end_of_stream_inside_a_line_is_reported() -> None:
    buf = LineBuffer()
    buf.feed(b"(a)\n(b")
    assert drain(buf) == [b"(a)"]
    assert not buf.at_eof
    buf.feed(b"")
    item = buf.next_line()
    assert isinstance(item, Truncated) and item.partial_bytes == 2
    assert buf.next_line() is None and buf.at_eof


def test_cap_must_be_positive() -> None:
    with pytest.raises(ValueError, match="positive"):
        LineBuffer(0)


def test_too_deep_line_is_refused_before_its_end_arrives() -> None:
    buf = LineBuffer(max_line_bytes=10**6, max_depth=8)
    items: list[object] = []
    peak = 0
    for _ in range(100_000):  # 100,000 '(' one byte at a time, no newline yet
        buf.feed(b"(")
        while (item := buf.next_line()) is not None:
            items.append(item)
        peak = max(peak, buf.buffered_bytes)
    assert len(items) == 1 and isinstance(items[0], TooDeep) and items[0].limit == 8
    assert peak <= 9  # refused at the ninth '(' and skipped from then on
    buf.feed(b")))\n(a (b))\n")
    assert drain(buf) == [b"(a (b))"]


@pytest.mark.parametrize(
    "line, refused",
    [
        (b"(a (b (c)))", False),  # depth 3: exactly the cap
        (b"(a (b (c (d))))", True),
        (b'(a "((((((((" (b))', False),  # parentheses inside strings do not count
        (b'(a "\\\\" (b (c (d))))', True),  # an escaped backslash escapes nothing: the string closes
        (b'(a "\\"((((" (b))', False),  # an escaped quote stays inside the string
        (b"(a)(b)(c)(d)(e)", False),  # many lists, never deep
        (b")))))(((", False),  # unbalanced: left to the reader, never over-counted
    ],
)
def test_depth_prescan_counts_only_real_nesting(line: bytes, refused: bool) -> None:
    for step in (1, 2, 3, len(line)):
        buf = LineBuffer(max_line_bytes=1000, max_depth=3)
        got: list[object] = []
        for i in range(0, len(line), step):
            buf.feed(line[i : i + step])
            got += drain(buf)
        buf.feed(b"\n")
        got += drain(buf)
        assert got == (["TooDeep"] if refused else [line]), (line, step)


def test_depth_cap_must_be_positive() -> None:
    with pytest.raises(ValueError, match="max_depth"):
        LineBuffer(100, 0)
