/* The XML loader: streams a bond-graph file (docs/format.md) into the graph-building API.
 *
 * libxml2 parses in push mode with SAX callbacks only: no tree of the file is ever built, so
 * a 10^6-stage model costs the memory of its graph, not of a DOM as well. Each object is
 * checked against the tables (the element registry and bg_object_specs) the moment its start
 * tag is read, with the same rules the RELAX NG schema of `bond schema` states, and handed to
 * bg_graph_add_*; references wait for bg_graph_finish. An <instance> loads its part (a file of
 * its own, reported against that file) and adds it to the graph.
 *
 * Hostile input is the normal case. Entities are never expanded, no DTD is loaded, the
 * network is never touched, and a document with a DOCTYPE is refused the moment it is seen,
 * before a single entity is declared (so a "billion laughs" file costs nothing). Files must
 * be regular and at most 2 GiB.
 */
#define _GNU_SOURCE /* realpath, memrchr */
#include <errno.h>
#include <limits.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <libxml/SAX2.h>
#include <libxml/parser.h>
#include <libxml/parserInternals.h>
#include <libxml/xmlerror.h>

#include "build.h"

#if LIBXML_VERSION >= 21200
typedef const xmlError *XmlErrorArg;
#else
typedef xmlErrorPtr XmlErrorArg;
#endif

#define MAX_XML_ERRORS 1 /* libxml2's first error is the real one; the rest follow from it */
#define MAX_NESTING    32 /* compositions inside compositions */
#define MAX_FILE_BYTES ((size_t)INT32_MAX)
#define CHUNK_BYTES    (256 * 1024)
#define MAX_ATTRS      16 /* more is an error anyway: no object has that many */
#define MAX_DEPTH      256 /* as libxml2's own limit outside push mode */

typedef struct {
    BgGraph *graph;
    BgDiags *diags;
    const char *file; /* graph->file */
    const BgIncludeStack *stack;
    xmlParserCtxtPtr ctxt;
    BgTally errors;
    int nomem;
    int stopped; /* the root was wrong: nothing more is read */

    int depth;               /* open elements */
    int seen_root;
    const char *open_tag;    /* the outermost open element but the root, or the root (the
                              * parser's dictionary keeps the names while it runs) */
    const char *root_tag;
    int open_line, root_line;
    int object_line;         /* the depth-2 object being read */
    const char *object_kind; /* how messages name it: kind and id, formatted when needed */
    char object_ident[128];
    int object_has_ident;
    char object_label[300];
    int object_reported;     /* its content was already reported */
    int in_instance;         /* the object is an <instance>: <set> may follow */
    char instance_name[256];
    /* the object is a <field>: its attributes and its ports' (name/value lists ending with
     * NULL, each string owned), added to the graph when it ends */
    int in_field;
    char *field[4]; /* id, type, energy, label */
    char ***field_ports;
    int n_field_ports, cap_field_ports;

    /* libxml2 */
    int dtd_line; /* > 0: a DOCTYPE or entity declaration was seen there */
    int n_xml_errors;
    BgBuf generic; /* unstructured libxml2 messages, reported as one warning */

    BgGraph **parts; /* the instances' graphs: freed once the graph is finished */
    int n_parts, cap_parts;
} Load;

static BgGraph *load_stream(FILE *file, const char *text, size_t length, const char *name,
                            BgDiags *diags, const BgIncludeStack *stack);

/* The file's errors so far: the reader's own and those of the graph's builder. */
static int load_errors(Load *load)
{
    return bg_tally_errors(&load->errors, load->diags);
}

/* An error at a line of the file being read. */
#define LOAD_ERROR(load, code, line, ...)                                                          \
    bg_error_at((load)->diags, (code), BG_STAGE_LOAD, (BgLoc){(load)->file, (line)}, __VA_ARGS__)

/* Sets what messages call the object being read; the label is formatted only if one is. */
static void set_object(Load *load, const char *kind, const char *ident, size_t ident_length)
{
    load->object_kind = kind;
    load->object_has_ident = ident != NULL;
    if (ident) {
        size_t n = ident_length < sizeof load->object_ident ? ident_length : sizeof load->object_ident - 1;
        memcpy(load->object_ident, ident, n);
        load->object_ident[n] = '\0';
    }
}

static const char *object_label(Load *load)
{
    if (load->object_has_ident)
        snprintf(load->object_label, sizeof load->object_label, "%s '%s'", load->object_kind,
                 load->object_ident);
    else
        snprintf(load->object_label, sizeof load->object_label, "%s", load->object_kind);
    return load->object_label;
}

static void trim_copy(char *out, size_t size, const char *text)
{
    snprintf(out, size, "%s", text ? text : "");
    size_t length = strlen(out);
    while (length > 0 && (out[length - 1] == '\n' || out[length - 1] == ' ' ||
                          out[length - 1] == '\r' || out[length - 1] == '\t'))
        out[--length] = '\0';
}

/* ---- libxml2 callbacks: errors and DTDs ---------------------------------------------------- */

static void on_parse_error(void *user, XmlErrorArg error)
{
    Load *load = user;
    if (!load || !error || load->dtd_line) return; /* after a refused DTD: only echoes */
    if (error->level == XML_ERR_WARNING) return;
    if (load->n_xml_errors++ >= MAX_XML_ERRORS) return;
    char text[512];
    trim_copy(text, sizeof text, error->message);
    LOAD_ERROR(load, BG_ERR_XML, error->line, "malformed XML: %s", text);
}

/* Errors that reach libxml2's global channels (none should while we parse). */
static void on_global_error(void *user, XmlErrorArg error)
{
    Load *load = user;
    if (!load || !error || error->level == XML_ERR_WARNING) return;
    char text[512];
    trim_copy(text, sizeof text, error->message);
    LOAD_ERROR(load, BG_ERR_XML, error->line, "XML: %s", text);
}

static void on_generic_error(void *user, const char *fmt, ...)
{
    Load *load = user;
    if (!load || load->generic.length > 2000) return;
    char text[512];
    va_list args;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    bg_buf_append(&load->generic, text);
}

/* A DOCTYPE: stop right here, before its internal subset declares anything. */
static void refuse_dtd(void *user)
{
    Load *load = user;
    xmlParserCtxtPtr ctxt = load->ctxt;
    if (!load->dtd_line)
        load->dtd_line = ctxt->input && ctxt->input->line > 0 ? ctxt->input->line : 1;
    xmlStopParser(ctxt);
}

static void on_subset(void *user, const xmlChar *name, const xmlChar *external_id,
                      const xmlChar *system_id)
{
    (void)name, (void)external_id, (void)system_id;
    refuse_dtd(user);
}

static void on_entity_decl(void *user, const xmlChar *name, int type, const xmlChar *public_id,
                           const xmlChar *system_id, xmlChar *content)
{
    (void)name, (void)type, (void)public_id, (void)system_id, (void)content;
    refuse_dtd(user);
}

/* Only the five predefined entities exist: there is no DTD to declare others. */
static xmlEntityPtr on_get_entity(void *user, const xmlChar *name)
{
    (void)user;
    return xmlGetPredefinedEntity(name);
}

static void on_reference(void *user, const xmlChar *name)
{
    Load *load = user;
    (void)name;
    LOAD_ERROR(load, BG_ERR_XML, load->ctxt->input ? load->ctxt->input->line : 0,
               "DTDs and entities are not allowed");
}

/* The line where the start tag being reported begins. The parser calls startElementNs with
 * its cursor at the tag's closing "/>" or ">", and the tag's bytes are still in the buffer
 * (attribute values point into them), so counting newlines back to the '<' gives the start. */
static int start_tag_line(const xmlParserCtxt *ctxt)
{
    const xmlParserInput *input = ctxt->input;
    if (!input) return 0;
    int line = input->line;
    if (!input->base || !input->cur || input->cur <= input->base) return line;
    const xmlChar *lt = memrchr(input->base, '<', (size_t)(input->cur - input->base));
    if (!lt) return line;
    /* a tag spans lines rarely: usually one memchr finds no newline */
    for (const xmlChar *p = lt; (p = memchr(p, '\n', (size_t)(input->cur - p))); p++) line--;
    return line > 0 ? line : input->line;
}

/* ---- Attributes ---------------------------------------------------------------------------- */

/* The attributes of a start tag, as NUL-terminated name/value pairs (SAX2 gives values as
 * pointer ranges into its buffer). */
typedef struct {
    const char *pairs[2 * MAX_ATTRS + 2]; /* name, value, ..., NULL */
    int n;
    char *storage; /* NULL when small holds the values */
    char small[1024];
} Attrs;

/* Fills attrs from the SAX2 array; a namespaced attribute is reported against allowed. */
static int read_attrs(Load *load, int line, const char *label, const char *const *allowed,
                      int n_allowed, int nb_attributes, const xmlChar **attributes, Attrs *attrs)
{
    attrs->n = 0;
    attrs->storage = NULL;
    size_t bytes = 0;
    for (int i = 0; i < nb_attributes; i++)
        bytes += (size_t)(attributes[5 * i + 4] - attributes[5 * i + 3]) + 1;
    char *at = attrs->small;
    if (bytes + 1 > sizeof attrs->small) { /* the usual object fits in the struct */
        attrs->storage = at = bg_malloc(bytes + 1);
        if (!attrs->storage) {
            load->nomem = 1;
            return -1;
        }
    }
    for (int i = 0; i < nb_attributes; i++) {
        const char *local = (const char *)attributes[5 * i];
        const char *prefix = (const char *)attributes[5 * i + 1];
        size_t length = (size_t)(attributes[5 * i + 4] - attributes[5 * i + 3]);
        if (prefix || attributes[5 * i + 2]) {
            char names[512];
            bg_join_names(names, sizeof names, allowed, n_allowed);
            LOAD_ERROR(load, BG_ERR_SCHEMA, line, "%s: unknown attribute '%s%s%s' (allowed: %s)",
                       label ? label : object_label(load), prefix ? prefix : "", prefix ? ":" : "",
                       local, names);
            continue;
        }
        if (attrs->n >= MAX_ATTRS) {
            LOAD_ERROR(load, BG_ERR_SCHEMA, line, "%s: too many attributes",
                       label ? label : object_label(load));
            break;
        }
        memcpy(at, attributes[5 * i + 3], length);
        at[length] = '\0';
        attrs->pairs[2 * attrs->n] = local;
        attrs->pairs[2 * attrs->n + 1] = at;
        attrs->n++;
        at += length + 1;
    }
    attrs->pairs[2 * attrs->n] = NULL;
    return 0;
}

static const char *attr_get(const Attrs *attrs, const char *name)
{
    for (int k = 0; k < attrs->n; k++)
        if (bg_same(attrs->pairs[2 * k], name)) return attrs->pairs[2 * k + 1];
    return NULL;
}

/* The values of a fixed object's attributes by its spec; reports the unknown ones. */
static void spec_values(Load *load, int line, const char *label, BgObjectKind kind,
                        const Attrs *attrs, const char **values)
{
    const BgObjectSpec *spec = &bg_object_specs[kind];
    int n = 0;
    while (n < 4 && spec->attrs[n]) n++;
    for (int k = 0; k < 4; k++) values[k] = NULL;
    for (int a = 0; a < attrs->n; a++) {
        int found = -1;
        for (int k = 0; k < n && found < 0; k++)
            if (bg_same(attrs->pairs[2 * a], spec->attrs[k])) found = k;
        if (found >= 0) {
            values[found] = attrs->pairs[2 * a + 1];
            continue;
        }
        char allowed[512];
        bg_join_names(allowed, sizeof allowed, spec->attrs, n);
        LOAD_ERROR(load, BG_ERR_SCHEMA, line, "%s: unknown attribute '%s' (allowed: %s)",
                   label ? label : object_label(load), attrs->pairs[2 * a], allowed);
    }
}

/* ---- Objects ------------------------------------------------------------------------------- */

static void count_status(Load *load, BgStatus status)
{
    /* the graph's diags hold the message; count it so the load fails */
    if (status == BG_ERR_NOMEM) load->nomem = 1;
}


/* Names the object by kind and the value of its attribute ident_attr, before its attributes
 * are read (their messages name it). */
static void set_object_sax(Load *load, const char *kind, const char *ident_attr,
                           const xmlChar **attributes, int nb_attributes)
{
    for (int i = 0; i < nb_attributes; i++)
        if (!attributes[5 * i + 1] && bg_same((const char *)attributes[5 * i], ident_attr)) {
            set_object(load, kind, (const char *)attributes[5 * i + 3],
                       (size_t)(attributes[5 * i + 4] - attributes[5 * i + 3]));
            return;
        }
    set_object(load, kind, NULL, 0);
}

/* The value of plain attribute name in the SAX2 array, copied into out ("" if absent). */
static const char *sax_attr(const xmlChar **attributes, int nb_attributes, const char *name,
                            char *out, size_t size)
{
    for (int i = 0; i < nb_attributes; i++) {
        if (attributes[5 * i + 1] || !bg_same((const char *)attributes[5 * i], name)) continue;
        size_t length = (size_t)(attributes[5 * i + 4] - attributes[5 * i + 3]);
        snprintf(out, size, "%.*s", (int)(length < size ? length : size - 1),
                 (const char *)attributes[5 * i + 3]);
        return out;
    }
    return NULL;
}

static void read_element(Load *load, const BgElementType *type, int line, int nb_attributes,
                         const xmlChar **attributes)
{
    const char *allowed[BG_MAX_ATTRS + 2];
    int n_allowed = 0;
    allowed[n_allowed++] = "id";
    allowed[n_allowed++] = "label";
    for (int i = 0; i < type->n_attrs && n_allowed < BG_MAX_ATTRS + 2; i++) {
        int same = 0;
        for (int k = 0; k < n_allowed; k++) same |= bg_same(allowed[k], type->attrs[i].name);
        if (!same) allowed[n_allowed++] = type->attrs[i].name;
    }
    set_object_sax(load, bg_type_label(type), "id", attributes, nb_attributes);
    Attrs attrs;
    if (read_attrs(load, line, NULL, allowed, n_allowed, nb_attributes, attributes, &attrs) < 0)
        return;
    /* the API gets the id apart from the other attributes */
    const char *pairs[2 * MAX_ATTRS + 2];
    int n = 0;
    for (int k = 0; k < attrs.n; k++) {
        if (bg_same(attrs.pairs[2 * k], "id")) continue;
        pairs[n++] = attrs.pairs[2 * k];
        pairs[n++] = attrs.pairs[2 * k + 1];
    }
    pairs[n] = NULL;
    bg_graph_set_place(load->graph, NULL, line);
    count_status(load, bg_graph_add_element(load->graph, type->xml_name, attr_get(&attrs, "id"),
                                            pairs));
    bg_free(attrs.storage);
}

/* Loads the part of an <instance>, relative to the file being read. */
static BgGraph *load_part(Load *load, const char *name, const char *file_attr, int line)
{
    char path[PATH_MAX];
    const char *slash = strrchr(load->file, '/');
    if (file_attr[0] == '/' || !slash)
        snprintf(path, sizeof path, "%s", file_attr);
    else
        snprintf(path, sizeof path, "%.*s/%s", (int)(slash - load->file), load->file, file_attr);
    char real[PATH_MAX];
    if (!realpath(path, real)) {
        LOAD_ERROR(load, BG_ERR_GRAPH, line, "instance '%s': cannot open '%s': %s", name, path,
                   strerror(errno));
        return NULL;
    }
    int depth = 0;
    for (const BgIncludeStack *s = load->stack; s; s = s->parent) {
        if (strcmp(s->path, real) == 0) {
            LOAD_ERROR(load, BG_ERR_GRAPH, line,
                       "instance '%s': '%s' includes itself (include cycle)", name, path);
            return NULL;
        }
        depth++;
    }
    if (depth >= MAX_NESTING) {
        LOAD_ERROR(load, BG_ERR_GRAPH, line, "instance '%s': compositions nested deeper than %d",
                   name, MAX_NESTING);
        return NULL;
    }
    BgIncludeStack here = {real, load->stack};
    BgGraph *part = bg_load_path(path, load->diags, &here);
    if (!part)
        LOAD_ERROR(load, BG_ERR_GRAPH, line, "instance '%s': '%s' has errors (see above)", name,
                   path);
    return part;
}

static void read_instance(Load *load, int line, const Attrs *attrs)
{
    const char *values[4];
    spec_values(load, line, NULL, BG_OBJ_INSTANCE, attrs, values);
    const char *name = values[0], *file = values[1];
    load->in_instance = 0;
    if (!name || !file) {
        LOAD_ERROR(load, BG_ERR_SCHEMA, line, "instance: needs attributes 'name' and 'file'");
        return;
    }
    BgGraph *part = load_part(load, name, file, line);
    if (part) {
        if (bg_grow(&load->parts, &load->cap_parts, load->n_parts + 1, sizeof *load->parts) < 0) {
            bg_graph_free(part);
            load->nomem = 1;
            return;
        }
        load->parts[load->n_parts++] = part;
    }
    bg_graph_set_place(load->graph, NULL, line);
    count_status(load, bg_compose_add_instance(load->graph, name, part, file));
    load->in_instance = 1;
    snprintf(load->instance_name, sizeof load->instance_name, "%s", name);
}

static void start_field(Load *load, int line, const Attrs *attrs);

static void read_object(Load *load, BgObjectKind kind, int line, const Attrs *attrs)
{
    BgGraph *g = load->graph;
    if (kind == BG_OBJ_INSTANCE) {
        read_instance(load, line, attrs);
        return;
    }
    if (kind == BG_OBJ_FIELD) {
        start_field(load, line, attrs);
        return;
    }
    const char *v[4];
    spec_values(load, line, NULL, kind, attrs, v);
    bg_graph_set_place(g, NULL, line);
    BgStatus status = BG_OK;
    switch (kind) {
    case BG_OBJ_PARAMETER: status = bg_graph_add_parameter(g, v[0], v[1], v[2]); break;
    case BG_OBJ_SIGNAL:
        status = bg_graph_add_signal(g, v[0], v[1]);
        if (status == BG_OK && v[2]) status = bg_graph_set_unit(g, v[0], v[2]);
        break;
    case BG_OBJ_OUTPUT:
        status = bg_graph_add_output(g, v[0], v[1]);
        if (status == BG_OK && v[2]) status = bg_graph_set_unit(g, v[0], v[2]);
        break;
    case BG_OBJ_INTEGRAL:
        status = bg_graph_add_integral(g, v[0], v[1], v[2]);
        if (status == BG_OK && v[3]) status = bg_graph_set_unit(g, v[0], v[3]);
        break;
    case BG_OBJ_BOND: status = bg_graph_add_bond(g, v[0], v[1], v[2]); break;
    case BG_OBJ_CONNECT: status = bg_graph_connect(g, v[0], v[1]); break;
    case BG_OBJ_TABLE: { /* file: relative to the file being read, as an instance's */
        char path[PATH_MAX];
        const char *slash = strrchr(load->file, '/');
        if (v[2] && v[2][0] != '/' && slash)
            snprintf(path, sizeof path, "%.*s/%s", (int)(slash - load->file), load->file, v[2]);
        else if (v[2])
            snprintf(path, sizeof path, "%s", v[2]);
        status = bg_graph_add_table(g, v[0], v[1], v[2] ? path : NULL);
        break;
    }
    case BG_OBJ_PORT: {
        if (!v[0]) {
            LOAD_ERROR(load, BG_ERR_SCHEMA, line, "%s: missing attribute 'name'",
                       object_label(load));
            return;
        }
        int given = !!v[1] + !!v[2] + !!v[3];
        if (given != 1) {
            LOAD_ERROR(load, BG_ERR_SCHEMA, line,
                       "%s: give exactly one of 'element' (a power port), 'value' (a signal "
                       "output) or 'default' (a signal input)",
                       object_label(load));
            return;
        }
        BgPortKind port_kind = v[1] ? BG_PORT_POWER : v[2] ? BG_PORT_SIGNAL_OUT : BG_PORT_SIGNAL_IN;
        status = bg_graph_add_port(g, v[0], port_kind, v[1] ? v[1] : v[2] ? v[2] : v[3]);
        break;
    }
    default: break;
    }
    count_status(load, status);
}

/* ---- Fields: collected, then added whole ---- */

static char **copy_pairs(const Attrs *attrs)
{
    char **pairs = bg_calloc((size_t)attrs->n * 2 + 1, sizeof *pairs);
    for (int k = 0; pairs && k < 2 * attrs->n; k++)
        if (!(pairs[k] = bg_strdup(attrs->pairs[k]))) {
            for (int j = 0; j < k; j++) bg_free(pairs[j]);
            bg_free(pairs);
            return NULL;
        }
    return pairs;
}

static void clear_field(Load *load)
{
    for (int k = 0; k < 4; k++) {
        bg_free(load->field[k]);
        load->field[k] = NULL;
    }
    for (int p = 0; p < load->n_field_ports; p++) {
        for (int k = 0; load->field_ports[p][k]; k++) bg_free(load->field_ports[p][k]);
        bg_free(load->field_ports[p]);
    }
    bg_free(load->field_ports);
    load->field_ports = NULL;
    load->n_field_ports = load->cap_field_ports = 0;
    load->in_field = 0;
}

static void start_field(Load *load, int line, const Attrs *attrs)
{
    const char *values[4];
    spec_values(load, line, NULL, BG_OBJ_FIELD, attrs, values);
    clear_field(load);
    load->in_field = 1;
    for (int k = 0; k < 4; k++)
        if (values[k] && !(load->field[k] = bg_strdup(values[k]))) load->nomem = 1;
}

static void read_field_port(Load *load, const Attrs *attrs)
{
    if (bg_grow(&load->field_ports, &load->cap_field_ports, load->n_field_ports + 1,
                sizeof *load->field_ports) < 0) {
        load->nomem = 1;
        return;
    }
    char **pairs = copy_pairs(attrs);
    if (!pairs) {
        load->nomem = 1;
        return;
    }
    load->field_ports[load->n_field_ports++] = pairs;
}

static void end_field(Load *load)
{
    bg_graph_set_place(load->graph, NULL, load->object_line);
    count_status(load, bg_graph_add_field(load->graph, load->field[1], load->field[0],
                                          load->field[2], load->field[3],
                                          (const char *const *const *)load->field_ports,
                                          load->n_field_ports));
    clear_field(load);
}

static void read_set(Load *load, int line, const Attrs *attrs)
{
    const char *values[4];
    spec_values(load, line, "set", BG_OBJ_SET, attrs, values);
    bg_graph_set_place(load->graph, NULL, line);
    if (!values[0] || !values[1]) {
        LOAD_ERROR(load, BG_ERR_SCHEMA, line,
                   "instance '%s': expected <set name=\"...\" value=\"...\"/>",
                   load->instance_name);
        return;
    }
    count_status(load, bg_graph_set_instance_parameter(load->graph, load->instance_name,
                                                       values[0], values[1]));
}

/* ---- libxml2 callbacks: the document ------------------------------------------------------- */

static void read_root(Load *load, const char *tag, const xmlChar *uri, int line,
                      int nb_attributes, const xmlChar **attributes)
{
    if (uri && strcmp(tag, "bondgraph") == 0) {
        LOAD_ERROR(load, BG_ERR_SCHEMA, line,
                   "<bondgraph> is in namespace '%s'; bond-graph files use no namespace",
                   (const char *)uri);
        load->stopped = 1;
        return;
    }
    if (uri || strcmp(tag, "bondgraph") != 0) {
        LOAD_ERROR(load, BG_ERR_SCHEMA, line, "root element is <%s>, expected <bondgraph>", tag);
        load->stopped = 1;
        return;
    }
    static const char *const root_attrs[] = {"name"};
    Attrs attrs;
    if (read_attrs(load, line, "bondgraph", root_attrs, 1, nb_attributes, attributes, &attrs) < 0)
        return;
    for (int k = 0; k < attrs.n; k++) {
        if (strcmp(attrs.pairs[2 * k], "name") == 0) {
            count_status(load, bg_graph_set_name(load->graph, attrs.pairs[2 * k + 1]));
        } else {
            LOAD_ERROR(load, BG_ERR_SCHEMA, line,
                       "bondgraph: unknown attribute '%s' (allowed: name)", attrs.pairs[2 * k]);
        }
    }
    bg_free(attrs.storage);
}

/* Depth 1: the root, <bondgraph>. */
static void start_root(Load *load, const char *tag, const xmlChar *prefix, const xmlChar *uri,
                       int line, int nb_attributes, const xmlChar **attributes)
{
    if (prefix) {
        char full[300];
        snprintf(full, sizeof full, "%s:%s", (const char *)prefix, tag);
        LOAD_ERROR(load, BG_ERR_SCHEMA, line, "root element is <%s>, expected <bondgraph>", full);
        load->stopped = 1;
        return;
    }
    load->root_line = line;
    read_root(load, tag, uri, line, nb_attributes, attributes);
}

/* Depth 3: inside an object, only an instance's <set> belongs. */
static void start_inner(Load *load, const char *tag, const xmlChar *uri, int line,
                        int nb_attributes, const xmlChar **attributes)
{
    if (load->in_instance && !uri && strcmp(tag, "set") == 0) {
        Attrs attrs;
        if (read_attrs(load, line, "set", bg_object_specs[BG_OBJ_SET].attrs, 2, nb_attributes,
                       attributes, &attrs) < 0)
            return;
        read_set(load, line, &attrs);
        bg_free(attrs.storage);
        return;
    }
    if (load->in_field && !uri && strcmp(tag, "port") == 0) {
        const BgObjectSpec *spec = &bg_object_specs[BG_OBJ_FIELD_PORT];
        Attrs attrs;
        if (read_attrs(load, line, "field port", spec->attrs, 4, nb_attributes, attributes,
                       &attrs) < 0)
            return;
        bg_graph_set_place(load->graph, NULL, line);
        read_field_port(load, &attrs);
        bg_free(attrs.storage);
        return;
    }
    if (!load->object_reported)
        LOAD_ERROR(load, BG_ERR_SCHEMA, line, "%s: unexpected element <%s> inside it",
                   object_label(load), tag);
    load->object_reported = 1;
}

/* An unknown tag at depth 2: said once, and its id and name are kept from being reported as
 * unknown later. */
static void start_unknown(Load *load, const char *tag, const xmlChar *prefix, const xmlChar *uri,
                          int line, int nb_attributes, const xmlChar **attributes)
{
    snprintf(load->object_ident, sizeof load->object_ident, "<%s>", tag);
    set_object(load, load->object_ident, NULL, 0);
    char id[200], name[200];
    const char *id_value = sax_attr(attributes, nb_attributes, "id", id, sizeof id);
    const char *name_value = sax_attr(attributes, nb_attributes, "name", name, sizeof name);
    char known[512];
    bg_known_tags(known, sizeof known);
    if (uri && !prefix) {
        LOAD_ERROR(load, BG_ERR_SCHEMA, line,
                   "element <%s> is in namespace '%s'; bond-graph files use no namespace", tag,
                   (const char *)uri);
    } else if (prefix) {
        LOAD_ERROR(load, BG_ERR_SCHEMA, line, "unknown element type '%s:%s' (known: %s)",
                   (const char *)prefix, tag, known);
    } else {
        LOAD_ERROR(load, BG_ERR_SCHEMA, line, "unknown element type '%s' (known: %s)", tag, known);
    }
    bg_build_poison(load->graph, id_value, name_value);
}

/* Depth 2: an object of the graph, an element type or one of the other objects' tags. */
static void start_object(Load *load, const char *tag, const xmlChar *prefix, const xmlChar *uri,
                         int line, int nb_attributes, const xmlChar **attributes)
{
    load->object_line = line;
    load->object_reported = 0;
    load->in_instance = 0;
    const BgElementType *type = uri ? NULL : bg_registry_find(tag);
    if (type) {
        read_element(load, type, line, nb_attributes, attributes);
        return;
    }
    int kind = 0;
    while (kind < BG_OBJ_COUNT && (kind == BG_OBJ_SET || kind == BG_OBJ_FIELD_PORT ||
                                   !bg_same(bg_object_specs[kind].tag, tag)))
        kind++;
    if (uri || kind == BG_OBJ_COUNT) {
        start_unknown(load, tag, prefix, uri, line, nb_attributes, attributes);
        return;
    }
    Attrs attrs;
    const BgObjectSpec *spec = &bg_object_specs[kind];
    int n = 0;
    while (n < 4 && spec->attrs[n]) n++;
    set_object_sax(load, spec->tag, spec->attrs[0], attributes, nb_attributes);
    if (read_attrs(load, line, NULL, spec->attrs, n, nb_attributes, attributes, &attrs) < 0) return;
    read_object(load, (BgObjectKind)kind, line, &attrs);
    bg_free(attrs.storage);
}

static void on_start(void *user, const xmlChar *localname, const xmlChar *prefix,
                     const xmlChar *uri, int nb_namespaces, const xmlChar **namespaces,
                     int nb_attributes, int nb_defaulted, const xmlChar **attributes)
{
    (void)nb_namespaces, (void)namespaces, (void)nb_defaulted;
    Load *load = user;
    load->depth++;
    load->seen_root = 1;
    if (load->stopped || load->nomem) return;
    const char *tag = (const char *)localname;
    int line = start_tag_line(load->ctxt);
    if (load->depth > MAX_DEPTH) { /* the parser keeps a stack of open elements: bound it */
        LOAD_ERROR(load, BG_ERR_XML, line, "malformed XML: elements nested deeper than %d",
                   MAX_DEPTH);
        load->n_xml_errors++;
        load->stopped = 1;
        xmlStopParser(load->ctxt);
        return;
    }
    if (load->depth <= 2) { /* for the message of a file that ends too soon */
        load->open_tag = tag;
        load->open_line = line;
        if (load->depth == 1) load->root_tag = tag;
    }
    if (load->depth == 1)
        start_root(load, tag, prefix, uri, line, nb_attributes, attributes);
    else if (load->depth == 2)
        start_object(load, tag, prefix, uri, line, nb_attributes, attributes);
    else if (load->depth == 3)
        start_inner(load, tag, uri, line, nb_attributes, attributes);
    /* deeper: inside something reported already */
}

static void on_end(void *user, const xmlChar *localname, const xmlChar *prefix, const xmlChar *uri)
{
    (void)localname, (void)prefix, (void)uri;
    Load *load = user;
    if (load->depth == 2) {
        if (load->in_field && !load->stopped && !load->nomem) end_field(load);
        clear_field(load);
        load->in_instance = 0;
        load->open_tag = load->root_tag;
        load->open_line = load->root_line;
    }
    load->depth--;
}

static int is_blank(const xmlChar *text, int length)
{
    for (int i = 0; i < length; i++)
        if (text[i] != ' ' && text[i] != '\t' && text[i] != '\n' && text[i] != '\r') return 0;
    return 1;
}

static void on_text(void *user, const xmlChar *text, int length)
{
    Load *load = user;
    if (load->stopped || is_blank(text, length)) return;
    if (load->depth == 1) {
        /* the parser is at the text's end (it saw the next '<'): back to its first visible
         * character's line */
        int line = load->ctxt->input ? load->ctxt->input->line : 0;
        int first = 0;
        while (first < length && (text[first] == ' ' || text[first] == '\t' ||
                                  text[first] == '\n' || text[first] == '\r'))
            first++;
        for (int k = first; k < length && line > 1; k++) line -= text[k] == '\n';
        LOAD_ERROR(load, BG_ERR_SCHEMA, line, "unexpected text in <bondgraph>");
    } else if (load->depth == 2 && !load->object_reported) {
        LOAD_ERROR(load, BG_ERR_SCHEMA, load->object_line, "%s: unexpected text inside it",
                   object_label(load));
        load->object_reported = 1;
    }
}

/* ---- The whole load ------------------------------------------------------------------------ */

static void init_handler(xmlSAXHandler *sax)
{
    memset(sax, 0, sizeof *sax);
    sax->initialized = XML_SAX2_MAGIC;
    sax->startElementNs = on_start;
    sax->endElementNs = on_end;
    sax->characters = on_text;
    sax->cdataBlock = on_text;
    sax->internalSubset = on_subset;
    sax->externalSubset = on_subset;
    sax->entityDecl = on_entity_decl;
    sax->getEntity = on_get_entity;
    sax->reference = on_reference;
    sax->serror = on_parse_error;
}

/* Line ends as LF: libxml2 counts lines by LF only, so a file with CR-only line ends (old Mac
 * style) had every message at line 1. CR LF and a lone CR become LF, which is what XML's own
 * end-of-line handling makes of them anyway. in may be out (it only shrinks); *after_cr carries
 * a CR at a chunk's end over to the next. Returns the new length. */
static size_t lf_line_ends(const char *in, size_t length, char *out, int *after_cr)
{
    size_t j = 0;
    for (size_t i = 0; i < length; i++) {
        char c = in[i];
        if (c == '\n' && *after_cr) {
            *after_cr = 0;
            continue;
        }
        *after_cr = c == '\r';
        out[j++] = c == '\r' ? '\n' : c;
    }
    return j;
}

/* Feeds the parser from file (in chunks) or from text; 0, or -1 with the reason reported. */
static int feed(Load *load, FILE *file, const char *text, size_t length)
{
    int after_cr = 0;
    char *chunk = file ? bg_malloc(CHUNK_BYTES) : NULL;
    if (file && !chunk) {
        load->nomem = 1;
        return -1;
    }
    size_t total = 0;
    int status = 0;
    for (;;) {
        if (load->ctxt->instate == XML_PARSER_EOF || load->stopped || load->nomem) break;
        const char *at;
        size_t got;
        if (file) {
            got = fread(chunk, 1, CHUNK_BYTES, file);
            at = chunk;
            if (got == 0 && ferror(file)) {
                LOAD_ERROR(load, BG_ERR_IO, 0, "cannot read file: %s", strerror(errno));
                status = -1;
                break;
            }
        } else {
            got = length - total < CHUNK_BYTES ? length - total : CHUNK_BYTES;
            at = text + total;
        }
        total += got;
        if (total > MAX_FILE_BYTES) {
            LOAD_ERROR(load, BG_ERR_IO, 0, "cannot read file: larger than 2 GiB");
            status = -1;
            break;
        }
        if (got == 0) {
            /* libxml2's push parser says "Extra content at the end of the document" for an
             * empty or truncated file: say what it is */
            if (total == 0 || !load->seen_root) {
                if (load_errors(load) == 0)
                    LOAD_ERROR(load, BG_ERR_XML, 0, "malformed XML: the document is empty");
                load->n_xml_errors++;
            } else if (load->depth > 0 && load->open_tag) {
                if (load_errors(load) == 0)
                    LOAD_ERROR(load, BG_ERR_XML, load->open_line,
                               "malformed XML: the file ends inside <%s> (line %d)", load->open_tag,
                               load->open_line);
                load->n_xml_errors++;
            } else {
                xmlParseChunk(load->ctxt, NULL, 0, 1);
            }
            break;
        }
        if (after_cr || memchr(at, '\r', got)) {
            if (!chunk && !(chunk = bg_malloc(CHUNK_BYTES))) {
                load->nomem = 1;
                status = -1;
                break;
            }
            got = lf_line_ends(at, got, chunk, &after_cr);
            at = chunk;
        }
        xmlParseChunk(load->ctxt, at, (int)got, 0);
    }
    bg_free(chunk);
    return status;
}

/* Room for the objects a file of this size can hold, in the usual layout of one object per
 * line (a generated chain takes ~45 bytes an object); more only costs address space. */
#define BYTES_PER_OBJECT_GUESS 32
#define RESERVE_FROM_BYTES ((size_t)1 << 20) /* smaller files grow as they go */

static BgGraph *load_stream(FILE *file, const char *text, size_t length, const char *name,
                            BgDiags *diags, const BgIncludeStack *stack)
{
    /* errors are read back from the list: without the caller's, the load keeps its own */
    BgDiags *own_diags = diags ? NULL : bg_diags_new();
    if (!diags && !(diags = own_diags)) return NULL;
    Load load = {0};
    load.diags = diags;
    load.errors = bg_tally_start(diags, BG_STAGE_LOAD);
    load.stack = stack;
    BgGraph *g = bg_graph_new(name, diags);
    if (!g) {
        bg_diags_free(own_diags);
        return NULL;
    }
    if (file) {
        struct stat info;
        if (fstat(fileno(file), &info) == 0 && info.st_size > 0) length = (size_t)info.st_size;
    }
    if (length >= RESERVE_FROM_BYTES && length <= MAX_FILE_BYTES) {
        int guess = (int)(length / BYTES_PER_OBJECT_GUESS / 2);
        if (bg_graph_reserve(g, guess, guess) != BG_OK) load.nomem = 1;
    }
    load.graph = g;
    load.file = g->file;
    if (!file && !text) {
        LOAD_ERROR(&load, BG_ERR_USAGE, 0, "no text given");
    } else if (!file && length > MAX_FILE_BYTES) {
        LOAD_ERROR(&load, BG_ERR_IO, 0, "file too large (%zu bytes)", length);
    } else {
        xmlInitParser();
        /* libxml2 must not print: its global channels point at us for the duration. */
        xmlGenericErrorFunc old_generic = xmlGenericError;
        void *old_generic_context = xmlGenericErrorContext;
        xmlStructuredErrorFunc old_structured = xmlStructuredError;
        void *old_structured_context = xmlStructuredErrorContext;
        xmlSetGenericErrorFunc(&load, on_generic_error);
        xmlSetStructuredErrorFunc(&load, on_global_error);

        xmlSAXHandler sax;
        init_handler(&sax);
        load.ctxt = xmlCreatePushParserCtxt(&sax, &load, NULL, 0, g->file);
        if (!load.ctxt) {
            load.nomem = 1;
        } else {
            xmlCtxtUseOptions(load.ctxt, XML_PARSE_NONET);
            int fed = feed(&load, file, text, length);
            if (fed == 0 && load_errors(&load) == 0 && !load.dtd_line && !load.nomem &&
                !load.ctxt->wellFormed)
                LOAD_ERROR(&load, BG_ERR_XML, 0, "malformed XML");
            if (load.dtd_line)
                LOAD_ERROR(&load, BG_ERR_XML, load.dtd_line, "DTDs and entities are not allowed");
            else if (fed == 0 && load.depth == 0 && load_errors(&load) == 0 && !load.nomem &&
                     load.ctxt->wellFormed && !load.ctxt->nbChars &&
                     load.ctxt->instate != XML_PARSER_EOF)
                LOAD_ERROR(&load, BG_ERR_XML, 0, "malformed XML");
            xmlFreeParserCtxt(load.ctxt);
        }
        xmlSetGenericErrorFunc(old_generic_context, old_generic);
        xmlSetStructuredErrorFunc(old_structured_context, old_structured);
        xmlResetLastError(); /* libxml2 keeps a copy of the last error: give it back now */
    }
    char *generic = bg_buf_take(&load.generic);
    if (generic && *generic) {
        char trimmed[512];
        trim_copy(trimmed, sizeof trimmed, generic);
        bg_diag_add(diags, BG_WARNING, BG_ERR_XML, load.file, 0, BG_STAGE_LOAD, "libxml2: %s",
                    trimmed);
    }
    bg_free(generic);
    if (load.nomem) LOAD_ERROR(&load, BG_ERR_NOMEM, 0, "out of memory");
    /* finish even after errors of the file's own: it reports what the references miss too,
     * unless the XML itself is broken (then only the parser's message makes sense) */
    int xml_broken = load.dtd_line || load.n_xml_errors > 0 || load.stopped || load.nomem;
    if (!xml_broken) bg_graph_finish(g); /* its errors are the file's */
    for (int i = 0; i < load.n_parts; i++) bg_graph_free(load.parts[i]);
    bg_free(load.parts);
    clear_field(&load); /* a field the file broke off in */
    int failed = load_errors(&load) > 0 || xml_broken;
    bg_diags_free(own_diags);
    if (failed) {
        bg_graph_free(g);
        return NULL;
    }
    return g;
}

/* Opens a file for loading: regular files only (/dev/zero, a FIFO or a directory must not
 * eat memory or block). NULL with a diagnostic. */
static FILE *open_model(const char *path, BgDiags *diags)
{
    if (!path) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_USAGE, NULL, 0, BG_STAGE_LOAD, "no file name given");
        return NULL;
    }
    FILE *file = fopen(path, "rb");
    if (!file) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_IO, path, 0, BG_STAGE_LOAD, "cannot open file: %s",
                    strerror(errno));
        return NULL;
    }
    struct stat info;
    if (fstat(fileno(file), &info) != 0 || !S_ISREG(info.st_mode) ||
        (uintmax_t)info.st_size > (uintmax_t)MAX_FILE_BYTES) {
        int is_regular = fstat(fileno(file), &info) == 0 && S_ISREG(info.st_mode);
        fclose(file);
        bg_diag_add(diags, BG_ERROR, BG_ERR_IO, path, 0, BG_STAGE_LOAD, "cannot read file: %s",
                    is_regular ? "larger than 2 GiB" : "not a regular file");
        return NULL;
    }
    return file;
}

BgGraph *bg_load_path(const char *path, BgDiags *diags, const BgIncludeStack *stack)
{
    FILE *file = open_model(path, diags);
    if (!file) return NULL;
    BgGraph *graph = load_stream(file, NULL, 0, path, diags, stack);
    fclose(file);
    return graph;
}

BgGraph *bg_graph_load(const char *path, BgDiags *diags)
{
    /* the file heads the include chain, so a file that includes itself is caught at once */
    char real[PATH_MAX];
    if (path && realpath(path, real)) {
        BgIncludeStack here = {real, NULL};
        return bg_load_path(path, diags, &here);
    }
    return bg_load_path(path, diags, NULL);
}

BgGraph *bg_graph_load_stream(FILE *stream, const char *name, BgDiags *diags)
{
    if (!stream) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_USAGE, name, 0, BG_STAGE_LOAD, "no stream given");
        return NULL;
    }
    return load_stream(stream, NULL, 0, name ? name : "<stream>", diags, NULL);
}

BgGraph *bg_graph_load_memory(const char *text, size_t length, const char *name, BgDiags *diags)
{
    return load_stream(NULL, text, length, name ? name : "<memory>", diags, NULL);
}
