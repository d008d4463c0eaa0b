"""MkDocs hook: fill docs/reference/spec.md's marker with the generated key tables.

The tables come from the Spec model itself (rigc.editor.reference), so the
reference cannot drift from what rigc validates.
"""

MARKER = "<!-- rigc:spec-reference -->"


def on_page_markdown(markdown, page, config, files):
    if MARKER not in markdown:
        return markdown
    from rigc.editor.reference import spec_reference_markdown
    from rigc.compile.spec_model import spec_model
    from rigc.spec.schema import Header

    model, kinds, _ = spec_model()
    return markdown.replace(MARKER, spec_reference_markdown(model, tuple(Header.model_fields),
                                                            kinds))
