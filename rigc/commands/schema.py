"""`rigc schema`: write the JSON Schema editors use to complete and check specs.

The schema is generated from the assembled Spec model each time (so it is
never out of step with the rigc that writes it); the package also ships a
copy (rigc/editor/*.json) that tests keep current.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from rigc.commands.guard import guard


def schema_text(part: bool) -> str:
    """The spec (or part-file) schema as the JSON text rigc writes and ships."""
    from rigc.compile.spec_model import spec_model
    from rigc.editor.json_schema import source_schemas

    spec, part_file = source_schemas(spec_model()[0])
    return json.dumps(part_file if part else spec, indent=1, ensure_ascii=False) + "\n"


@click.command("schema")
@click.option("-o", "--output", default=None, metavar="FILE",
              help="Write the schema here (default: print it).")
@click.option("--part", is_flag=True,
              help="The schema of a part file a spec includes (no header) instead of a spec's.")
@guard
def schema(output: str | None, part: bool) -> None:
    """Write the JSON Schema (draft 2020-12) of the spec source format, for editors.

    Put `# yaml-language-server: $schema=rigc.schema.json` on a spec's first line
    (the path is relative to the spec) for completion and inline errors.
    """
    text = schema_text(part)
    if output is None:
        click.echo(text, nl=False)
        return
    from rigc.errors import Mark, SpecError
    from rigc.io.atomic import atomic_write_text

    if Path(output).is_dir():
        raise SpecError(f"'{output}' is a folder; give a file name such as "
                        f"{Path(output) / 'rigc.schema.json'}", Mark("-o"))
    atomic_write_text(Path(output), text)
    click.echo(f"wrote {output}")
