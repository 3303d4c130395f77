/* The RELAX NG schema of the file format, generated from the element registry and the fixed
 * objects' table (bg_object_specs), for outside tools and `bond schema`. The loader checks the
 * same rules from the same tables as it streams; tests/test_load.c keeps the two in agreement. */
#include <string.h>

#include "build.h"

/* Help text inside an XML comment: no "--", no markup trouble. */
static void append_comment(BgBuf *buf, const char *indent, const char *name, const char *help)
{
    bg_buf_printf(buf, "%s<!-- %s: ", indent, name);
    for (const char *p = help ? help : ""; *p; p++) {
        char c[2] = {*p, '\0'};
        if (*p == '-' && (p[1] == '-' || p[1] == '\0')) c[0] = '_';
        bg_buf_append(buf, c);
    }
    bg_buf_append(buf, " -->\n");
}

static void append_attr(BgBuf *buf, const char *name, int optional, int identifier)
{
    const char *content = identifier ? "<ref name=\"identifier\"/>" : "<text/>";
    if (optional)
        bg_buf_printf(buf, "      <optional><attribute name=\"%s\">%s</attribute></optional>\n",
                      name, content);
    else
        bg_buf_printf(buf, "      <attribute name=\"%s\">%s</attribute>\n", name, content);
}

static void append_object(BgBuf *buf, BgObjectKind kind)
{
    const BgObjectSpec *spec = &bg_object_specs[kind];
    for (int a = 0; a < 4 && spec->attrs[a]; a++)
        append_attr(buf, spec->attrs[a], !(spec->required >> a & 1), spec->identifiers >> a & 1);
}

char *bg_schema_text(void)
{
    BgBuf buf = {0};
    bg_buf_append(&buf,
                  "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
                  "<!-- The libbond bond-graph file format (docs/format.md), generated from the\n"
                  "     element registry. Attribute combinations are checked by the loader. -->\n"
                  "<grammar xmlns=\"http://relaxng.org/ns/structure/1.0\"\n"
                  "         datatypeLibrary=\"http://www.w3.org/2001/XMLSchema-datatypes\">\n"
                  "  <start>\n"
                  "    <element name=\"bondgraph\">\n"
                  "      <optional><attribute name=\"name\"><text/></attribute></optional>\n"
                  "      <zeroOrMore>\n"
                  "        <choice>\n");
    for (int i = 0; i < bg_registry_count; i++)
        bg_buf_printf(&buf, "          <ref name=\"element.%s\"/>\n", bg_registry[i]->xml_name);
    for (int k = 0; k < BG_OBJ_COUNT; k++)
        if (k != BG_OBJ_SET && k != BG_OBJ_FIELD_PORT)
            bg_buf_printf(&buf, "          <ref name=\"object.%s\"/>\n", bg_object_specs[k].tag);
    bg_buf_append(
        &buf, "        </choice>\n"
              "      </zeroOrMore>\n"
              "    </element>\n"
              "  </start>\n"
              "  <!-- ids and names: the loader requires [A-Za-z_][A-Za-z0-9_]* (an xsd:pattern\n"
              "       here would be recompiled by libxml2 for every value it checks) -->\n"
              "  <define name=\"identifier\">\n"
              "    <data type=\"NCName\"/>\n"
              "  </define>\n");
    for (int i = 0; i < bg_registry_count; i++) {
        const BgElementType *type = bg_registry[i];
        append_comment(&buf, "  ", type->xml_name, type->help);
        bg_buf_printf(&buf, "  <define name=\"element.%s\">\n    <element name=\"%s\">\n",
                      type->xml_name, type->xml_name);
        append_attr(&buf, "id", 0, 1);
        append_attr(&buf, "label", 1, 0);
        for (int a = 0; a < type->n_attrs; a++) {
            const BgAttrSpec *spec = &type->attrs[a];
            if (strcmp(spec->name, "id") == 0 || strcmp(spec->name, "label") == 0) continue;
            append_comment(&buf, "      ", spec->name, spec->help);
            append_attr(&buf, spec->name, 1, spec->kind == BG_ATTR_NAME);
        }
        bg_buf_append(&buf, "    </element>\n  </define>\n");
    }
    for (int k = 0; k < BG_OBJ_COUNT; k++) {
        if (k == BG_OBJ_SET || k == BG_OBJ_FIELD_PORT) continue;
        const BgObjectSpec *spec = &bg_object_specs[k];
        append_comment(&buf, "  ", spec->tag, spec->help);
        bg_buf_printf(&buf, "  <define name=\"object.%s\">\n    <element name=\"%s\">\n", spec->tag,
                      spec->tag);
        append_object(&buf, (BgObjectKind)k);
        if (k == BG_OBJ_INSTANCE) {
            const BgObjectSpec *set = &bg_object_specs[BG_OBJ_SET];
            append_comment(&buf, "      ", set->tag, set->help);
            bg_buf_append(&buf, "      <zeroOrMore>\n    <element name=\"set\">\n");
            append_object(&buf, BG_OBJ_SET);
            bg_buf_append(&buf, "    </element>\n      </zeroOrMore>\n");
        }
        if (k == BG_OBJ_FIELD) {
            const BgObjectSpec *port = &bg_object_specs[BG_OBJ_FIELD_PORT];
            append_comment(&buf, "      ", port->tag, port->help);
            bg_buf_append(&buf, "      <oneOrMore>\n    <element name=\"port\">\n");
            append_object(&buf, BG_OBJ_FIELD_PORT);
            bg_buf_append(&buf, "    </element>\n      </oneOrMore>\n");
        }
        bg_buf_append(&buf, "    </element>\n  </define>\n");
    }
    bg_buf_append(&buf, "</grammar>\n");
    return bg_buf_take(&buf);
}
