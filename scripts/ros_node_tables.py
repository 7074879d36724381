"""Print the parameter tables of docs/ros_node.md from the schema (ridepsd.online.config).

    python scripts/ros_node_tables.py > /tmp/tables.md   # paste into docs/ros_node.md

tests/test_config.py checks the document against the schema, row by row.
"""

from ridepsd.online.config import SETTINGS, measured_settings


def _range(s) -> str:
    if s.choices:
        return ", ".join(s.choices)
    return f"{s.low:g} .. {s.high:g}" if s.low is not None else ""


def _row(s, name=None) -> str:
    default = f'"{s.default}"' if isinstance(s.default, str) else f"{s.default:g}"
    when = "runtime" if s.runtime else "start"
    return (
        f"| `{name or s.name}` | {s.type_name} | {default} | {s.unit} | {_range(s)} | {when} "
        f"| {s.description} |"
    )


HEADER = (
    "| name | type | default | unit | range | set at | description |\n|---|---|---|---|---|---|---|"
)


def main() -> None:
    print(HEADER)
    for s in SETTINGS:
        print(_row(s))
    for channel in ("body_acc", "wheel1_acc"):
        print()
        print(HEADER)
        for s in measured_settings(channel):
            print(_row(s))


if __name__ == "__main__":
    main()
