/* The XML loader: reads a bond-graph file (docs/format.md) into a BgGraph.
 *
 * Hostile input is the normal case. libxml2 parses without entity expansion, DTD loading or
 * network access, and a document with a DOCTYPE is refused the moment it is seen, before a
 * single entity is declared (so a "billion laughs" file costs nothing). The tree is then
 * checked by hand for the common mistakes (unknown tags and attributes, missing ones), which
 * gives better messages than RELAX NG can, and validated against the schema generated from the
 * registry as a backstop.
 *
 * Building takes two passes over the children of <bondgraph>: the first declares every id and
 * name, the second resolves bonds and parses expressions, so references may point forward.
 * After that come ports, the dependency order of parameters and signals and the types' own
 * checks. Every step is linear in the size of the file and iterative: a generated chain of a
 * million objects loads like a small one. Errors are collected; an object whose declaration
 * failed is remembered as "poisoned" so that references to it do not cascade into nonsense.
 */
#include <errno.h>
#include <sys/stat.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <libxml/SAX2.h>
#include <libxml/parser.h>
#include <libxml/relaxng.h>
#include <libxml/tree.h>
#include <libxml/xmlerror.h>

#include "internal.h"

#if LIBXML_VERSION >= 21200
typedef const xmlError *XmlErrorArg;
#else
typedef xmlErrorPtr XmlErrorArg;
#endif

#define STAGE             "load"
#define POISONED          (-2) /* value in a name map: declared by a rejected object */
#define MAX_XML_ERRORS    1    /* libxml2's first error is the real one; the rest follow from it */
#define MAX_SCHEMA_ERRORS 10
#define MAX_CYCLE_NAMES   12

/* ---- The fixed objects and their attributes ------------------------------------------------ */

typedef enum {
    OBJ_PARAMETER,
    OBJ_SIGNAL,
    OBJ_OUTPUT,
    OBJ_INTEGRAL,
    OBJ_BOND,
    OBJ_PORT,
    OBJ_COUNT
} ObjectKind;

typedef struct {
    const char *tag;
    const char *attrs[4]; /* attrs[0] identifies the object in messages */
    unsigned required;    /* bit k: attrs[k] is required */
    unsigned identifiers; /* bit k: attrs[k] must be an identifier */
    const char *help;
} ObjectSpec;

enum { A_NAME = 0, A_VALUE = 1, A_UNIT = 2 }; /* parameter, signal, output */
enum { A_RATE = 1, A_INIT = 2 };              /* integral */
enum { A_ID = 0, A_FROM = 1, A_TO = 2 };      /* bond */

/* required and identifiers: bit k stands for attrs[k] */
static const ObjectSpec object_specs[OBJ_COUNT] = {
    [OBJ_PARAMETER] = {.tag = "parameter",
                       .attrs = {"name", "value", "unit"},
                       .required = 3,
                       .identifiers = 1,
                       .help = "a number or an expression of other parameters"},
    [OBJ_SIGNAL] = {.tag = "signal",
                    .attrs = {"name", "value"},
                    .required = 3,
                    .identifiers = 1,
                    .help = "an expression of t, parameters, states, bond variables, signals"},
    [OBJ_OUTPUT] = {.tag = "output",
                    .attrs = {"name", "value"},
                    .required = 3,
                    .identifiers = 1,
                    .help = "a signal that `bond equations` prints"},
    [OBJ_INTEGRAL] = {.tag = "integral",
                      .attrs = {"name", "rate", "init"},
                      .required = 3,
                      .identifiers = 1,
                      .help = "a state with d(name)/dt = rate; init: an expression of parameters"},
    [OBJ_BOND] = {.tag = "bond",
                  .attrs = {"id", "from", "to"},
                  .required = 7,
                  .identifiers = 7,
                  .help = "a power bond; power e*f flows from -> to"},
    [OBJ_PORT] = {.tag = "port",
                  .attrs = {"name", "element", "value", "default"},
                  .required = 1,
                  .identifiers = 3,
                  .help = "a port for composition: power (element: its stand-in one-port), "
                          "signal output (value), or signal input (default, its standalone value)"},
};
enum { A_ELEMENT = 1, A_PORT_VALUE = 2, A_DEFAULT = 3 }; /* port */

/* Names an expression may not declare: time, pi, the functions, effort() and flow(). */
typedef struct {
    const char *text;
    int arity;
} OpName;

static const OpName op_names[] = {
#define OP_NAME(op, text, arity) {text, arity},
    EX_OP_LIST(OP_NAME)
#undef OP_NAME
};
static const char *const reserved_extra[] = {"t", "pi", "pow", "effort", "flow"};

static int is_ident_start(int c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_';
}

/* [A-Za-z_][A-Za-z0-9_]*; in a flattened composition also scoped: board.alpha1. */
static int is_identifier_in(const char *text, int scoped)
{
    if (!text || !is_ident_start((unsigned char)*text)) return 0;
    for (const char *p = text + 1; *p; p++) {
        if (scoped && *p == '.' && is_ident_start((unsigned char)p[1])) continue;
        if (!is_ident_start((unsigned char)*p) && !(*p >= '0' && *p <= '9')) return 0;
    }
    return 1;
}

static int is_reserved(const char *name)
{
    for (size_t i = 0; i < sizeof op_names / sizeof op_names[0]; i++)
        if (op_names[i].arity > 0 && strcmp(op_names[i].text, name) == 0) return 1;
    for (size_t i = 0; i < sizeof reserved_extra / sizeof reserved_extra[0]; i++)
        if (strcmp(reserved_extra[i], name) == 0) return 1;
    return 0;
}

static int type_attr(const BgElementType *type, const char *name)
{
    for (int i = 0; i < type->n_attrs; i++)
        if (strcmp(type->attrs[i].name, name) == 0) return i;
    return -1;
}

/* ---- The load in progress ------------------------------------------------------------------ */

typedef struct {
    const char *rate, *init;
} StateText;

typedef struct {
    const char *from, *to;
} BondEnds;

typedef struct {
    BgGraph *graph;
    BgDiags *diags;
    const char *file; /* graph->file */
    int scoped;       /* a flattened composition: names may be scoped (board.alpha1) */
    const BgIncludeStack *stack;
    int n_errors;     /* ours, counted even when diags is NULL */
    int nomem;
    /* Set when a bond end or an element is missing: port counts and the types' checks would
     * only repeat the problem in other words. */
    int structure_broken;

    /* libxml2 */
    int dtd_line; /* > 0: a DOCTYPE or entity declaration was seen there */
    int n_xml_errors;
    BgBuf generic; /* unstructured libxml2 messages, reported as one warning */

    /* capacities of the graph's arrays */
    int cap_elements, cap_bonds, cap_params, cap_signals, cap_states, cap_vars;

    /* pass 1 -> pass 2: texts still to parse or resolve (pointers into the XML tree) */
    const char **param_text;  /* per parameter */
    const char **signal_text; /* per signal */
    StateText *state_text;    /* per state (integrals) */
    BondEnds *bond_ends;      /* per bond */
    int cap_param_text, cap_signal_text, cap_state_text, cap_bond_text;
    unsigned char *element_bad; /* per element: an attribute failed; skip its check */
    int cap_element_bad;

    /* ports: checked once the elements and bonds are known */
    struct PortDecl {
        const char *name, *element, *value;
        int line;
    } *ports;
    int n_ports, cap_ports;
    BgNameMap *port_names;
} Load;

static void load_error(Load *load, BgStatus code, int line, const char *fmt, ...) BG_PRINTF(4, 5);

static void load_error(Load *load, BgStatus code, int line, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    bg_diag_vadd(load->diags, BG_ERROR, code, load->file, line, STAGE, fmt, args);
    va_end(args);
    load->n_errors++;
}

static int node_line(const xmlNode *node)
{
    if (!node) return 0;
    if (node->_private) return (int)(intptr_t)node->_private; /* set while parsing */
    long line = xmlGetLineNo(node);
    return line > 0 && line < INT32_MAX ? (int)line : 0;
}

/* ---- libxml2 callbacks --------------------------------------------------------------------- */

static void trim_copy(char *out, size_t size, const char *text)
{
    snprintf(out, size, "%s", text ? text : "");
    size_t length = strlen(out);
    while (length > 0 && (out[length - 1] == '\n' || out[length - 1] == ' ' ||
                          out[length - 1] == '\r' || out[length - 1] == '\t'))
        out[--length] = '\0';
}

static void on_parse_error(void *user, XmlErrorArg error)
{
    xmlParserCtxtPtr ctxt = user;
    Load *load = ctxt ? ctxt->_private : NULL;
    if (!load || !error || load->dtd_line) return; /* after a refused DTD: only echoes */
    if (error->level == XML_ERR_WARNING) return;
    if (load->n_xml_errors++ >= MAX_XML_ERRORS) return;
    char text[512];
    trim_copy(text, sizeof text, error->message);
    load_error(load, BG_ERR_XML, error->line, "malformed XML: %s", text);
}

/* Errors that reach libxml2's global channels (none should while we parse and validate). */
static void on_global_error(void *user, XmlErrorArg error)
{
    Load *load = user;
    if (!load || !error || error->level == XML_ERR_WARNING) return;
    char text[512];
    trim_copy(text, sizeof text, error->message);
    load_error(load, BG_ERR_XML, error->line, "XML: %s", text);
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

static void on_schema_error(void *user, XmlErrorArg error)
{
    Load *load = user;
    if (!load || !error || error->level == XML_ERR_WARNING) return;
    if (load->n_xml_errors++ >= MAX_SCHEMA_ERRORS) return;
    char text[512];
    trim_copy(text, sizeof text, error->message);
    int line = error->node ? node_line(error->node) : error->line;
    load_error(load, BG_ERR_SCHEMA, line, "not a valid bond-graph file: %s", text);
}

/* A DOCTYPE: stop right here, before its internal subset declares anything. */
static void refuse_dtd(void *ctx)
{
    xmlParserCtxtPtr ctxt = ctx;
    Load *load = ctxt->_private;
    if (!load->dtd_line)
        load->dtd_line = ctxt->input && ctxt->input->line > 0 ? ctxt->input->line : 1;
    xmlStopParser(ctxt);
}

static void on_subset(void *ctx, const xmlChar *name, const xmlChar *external_id,
                      const xmlChar *system_id)
{
    (void)name, (void)external_id, (void)system_id;
    refuse_dtd(ctx);
}

static void on_entity_decl(void *ctx, const xmlChar *name, int type, const xmlChar *public_id,
                           const xmlChar *system_id, xmlChar *content)
{
    (void)name, (void)type, (void)public_id, (void)system_id, (void)content;
    refuse_dtd(ctx);
}

/* The line where the start tag being reported begins. The parser calls startElementNs with
 * its cursor at the tag's closing "/>" or ">", and the tag's bytes are still in the buffer
 * (attribute values point into them), so counting newlines back to the '<' gives the start. */
static int start_tag_line(const xmlParserCtxt *ctxt)
{
    const xmlParserInput *input = ctxt->input;
    int line = input->line;
    if (!input->base || !input->cur) return line;
    for (const xmlChar *p = input->cur; p > input->base;) {
        p--;
        if (*p == '<') return line > 0 ? line : input->line;
        if (*p == '\n') line--;
    }
    return input->line;
}

/* Elements keep their line in _private: libxml2's own field stops at 65535, and it holds the
 * line where the start tag ends rather than where it begins. */
static void on_start_element(void *ctx, const xmlChar *localname, const xmlChar *prefix,
                             const xmlChar *uri, int nb_namespaces, const xmlChar **namespaces,
                             int nb_attributes, int nb_defaulted, const xmlChar **attributes)
{
    xmlParserCtxtPtr ctxt = ctx;
    xmlNodePtr parent = ctxt->node;
    xmlSAX2StartElementNs(ctx, localname, prefix, uri, nb_namespaces, namespaces, nb_attributes,
                          nb_defaulted, attributes);
    if (ctxt->node && ctxt->node != parent && ctxt->input)
        ctxt->node->_private = (void *)(intptr_t)start_tag_line(ctxt);
}

static xmlDocPtr parse_xml(Load *load, const char *text, int length)
{
    xmlParserCtxtPtr ctxt = xmlNewParserCtxt();
    if (!ctxt) {
        load->nomem = 1;
        return NULL;
    }
    ctxt->_private = load;
    ctxt->sax->serror = on_parse_error;
    ctxt->sax->internalSubset = on_subset;
    ctxt->sax->externalSubset = on_subset;
    ctxt->sax->entityDecl = on_entity_decl;
    ctxt->sax->startElementNs = on_start_element;
    xmlDocPtr doc = xmlCtxtReadMemory(ctxt, text, length, NULL, NULL,
                                      XML_PARSE_NONET | XML_PARSE_NOBLANKS | XML_PARSE_COMPACT);
    if (doc && load->n_errors == 0 && !load->dtd_line && !ctxt->wellFormed) {
        /* not well-formed without a message: say so rather than go on */
        load_error(load, BG_ERR_XML, 0, "malformed XML");
    }
    xmlFreeParserCtxt(ctxt);
    if (doc && (load->dtd_line || doc->intSubset || doc->extSubset)) {
        if (!load->dtd_line) load->dtd_line = 1;
        xmlFreeDoc(doc);
        doc = NULL;
    }
    if (load->dtd_line) {
        load_error(load, BG_ERR_XML, load->dtd_line, "DTDs and entities are not allowed");
    } else if (!doc && load->n_errors == 0) {
        load_error(load, BG_ERR_XML, 0, "malformed XML");
    }
    if (doc && load->n_errors > 0) {
        xmlFreeDoc(doc);
        doc = NULL;
    }
    return doc;
}

/* ---- Growing the graph's arrays ------------------------------------------------------------ */

static int grow(Load *load, void *array, int *capacity, int need, size_t size)
{
    if (bg_grow(array, capacity, need, size) == 0) return 0;
    load->nomem = 1;
    return -1;
}

static int add_var(Load *load, BgVarKind kind, int index)
{
    BgGraph *g = load->graph;
    if (grow(load, &g->vars, &load->cap_vars, g->n_vars + 1, sizeof *g->vars) < 0) return -1;
    g->vars[g->n_vars] = (BgVar){kind, index};
    return g->n_vars++;
}

static char *copy_text(Load *load, const char *text)
{
    if (!text) return NULL;
    char *copy = bg_strdup(text);
    if (!copy) load->nomem = 1;
    return copy;
}

/* ---- Attributes of a node ------------------------------------------------------------------ */

static const char *attr_value(const xmlAttr *attr)
{
    const xmlNode *child = attr->children;
    if (!child) return "";
    if ((child->type == XML_TEXT_NODE || child->type == XML_CDATA_SECTION_NODE) && !child->next)
        return child->content ? (const char *)child->content : "";
    return NULL; /* entity references: cannot happen once DTDs are refused */
}

static const char *find_attr(const xmlNode *node, const char *name)
{
    for (const xmlAttr *attr = node->properties; attr; attr = attr->next)
        if (!attr->ns && strcmp((const char *)attr->name, name) == 0) return attr_value(attr);
    return NULL;
}

static void join_names(char *out, size_t size, const char *const *names, int n)
{
    size_t used = 0;
    out[0] = '\0';
    for (int i = 0; i < n && used < size; i++) {
        int wrote = snprintf(out + used, size - used, "%s%s", i ? ", " : "", names[i]);
        if (wrote < 0) break;
        used += (size_t)wrote;
    }
}

/* Fills values[k] for the allowed attribute names[k] (NULL when absent) and reports the others. */
static void read_attrs(Load *load, const xmlNode *node, const char *label, const char *const *names,
                       int n_names, const char **values)
{
    for (int k = 0; k < n_names; k++) values[k] = NULL;
    for (const xmlAttr *attr = node->properties; attr; attr = attr->next) {
        int found = -1;
        if (!attr->ns)
            for (int k = 0; k < n_names && found < 0; k++)
                if (strcmp((const char *)attr->name, names[k]) == 0) found = k;
        if (found >= 0) {
            values[found] = attr_value(attr);
            if (!values[found]) {
                load_error(load, BG_ERR_XML, node_line(node), "DTDs and entities are not allowed");
                values[found] = "";
            }
            continue;
        }
        char allowed[512];
        join_names(allowed, sizeof allowed, names, n_names);
        if (attr->ns && attr->ns->prefix)
            load_error(load, BG_ERR_SCHEMA, node_line(node),
                       "%s: unknown attribute '%s:%s' (allowed: %s)", label,
                       (const char *)attr->ns->prefix, (const char *)attr->name, allowed);
        else
            load_error(load, BG_ERR_SCHEMA, node_line(node),
                       "%s: unknown attribute '%s' (allowed: %s)", label, (const char *)attr->name,
                       allowed);
    }
}

static int is_blank(const char *text)
{
    for (; text && *text; text++)
        if (*text != ' ' && *text != '\t' && *text != '\n' && *text != '\r') return 0;
    return 1;
}

/* Objects hold nothing but attributes (comments are fine). */
static void check_empty(Load *load, const xmlNode *node, const char *label)
{
    for (const xmlNode *child = node->children; child; child = child->next) {
        if (child->type == XML_ELEMENT_NODE) {
            load_error(load, BG_ERR_SCHEMA, node_line(child),
                       "%s: unexpected element <%s> inside it", label, (const char *)child->name);
            return;
        }
        if ((child->type == XML_TEXT_NODE || child->type == XML_CDATA_SECTION_NODE) &&
            !is_blank((const char *)child->content)) {
            load_error(load, BG_ERR_SCHEMA, node_line(node), "%s: unexpected text inside it",
                       label);
            return;
        }
        if (child->type == XML_ENTITY_REF_NODE) {
            load_error(load, BG_ERR_XML, node_line(node), "DTDs and entities are not allowed");
            return;
        }
    }
}

/* ---- Declarations (pass 1) ----------------------------------------------------------------- */

static const char *kind_label(const BgElementType *type)
{
    if (strcmp(type->xml_name, "zero") == 0) return "0-junction";
    if (strcmp(type->xml_name, "one") == 0) return "1-junction";
    return type->symbol;
}

static int var_line(const BgGraph *g, int var)
{
    if (var < 0 || var >= g->n_vars) return 0;
    const BgVar *v = &g->vars[var];
    switch (v->kind) {
    case BG_VAR_PARAM: return g->params[v->index].loc.line;
    case BG_VAR_STATE: return g->states[v->index].loc.line;
    case BG_VAR_SIGNAL: return g->signals[v->index].loc.line;
    default: return 0;
    }
}

/* Puts a parameter, signal or state name into the shared namespace; hint follows a duplicate. */
static void declare_name(Load *load, const char *label, const char *name, int var, int line,
                         const char *hint)
{
    if (!is_identifier_in(name, load->scoped)) {
        load_error(load, BG_ERR_NAME, line, "%s: '%s' is not a valid name (letters, digits, _)",
                   label, name);
        return;
    }
    if (is_reserved(name)) {
        load_error(load, BG_ERR_NAME, line, "%s: '%s' is a reserved name", label, name);
        return;
    }
    int put = bg_names_put(load->graph->names, name, var);
    if (put < 0) {
        load->nomem = 1;
    } else if (put > 0) {
        int first = bg_names_get(load->graph->names, name);
        if (first == POISONED) return; /* its declaration was already reported */
        load_error(load, BG_ERR_NAME, line, "duplicate name '%s' (first defined at line %d)%s",
                   name, var_line(load->graph, first), hint ? hint : "");
    }
}

static int add_state(Load *load, const char *name, BgStateKind kind, int element, BgLoc loc,
                     const char *rate_text, const char *init_text)
{
    BgGraph *g = load->graph;
    if (grow(load, &g->states, &load->cap_states, g->n_states + 1, sizeof *g->states) < 0 ||
        grow(load, &load->state_text, &load->cap_state_text, g->n_states + 1,
             sizeof *load->state_text) < 0)
        return -1;
    int index = g->n_states;
    BgState *state = &g->states[index];
    *state = (BgState){NULL, kind, element, EX_NONE, EX_NONE, loc, -1};
    state->name = copy_text(load, name);
    load->state_text[index] = (StateText){rate_text, init_text};
    g->n_states++;
    state->var = add_var(load, BG_VAR_STATE, index);
    return state->name && state->var >= 0 ? index : -1;
}

static void declare_element(Load *load, const xmlNode *node, const BgElementType *type)
{
    BgGraph *g = load->graph;
    const char *names[BG_MAX_ATTRS + 2];
    const char *values[BG_MAX_ATTRS + 2];
    int n_names = 0;
    names[n_names++] = "id";
    names[n_names++] = "label";
    int table_at[BG_MAX_ATTRS]; /* table slot -> index in names */
    for (int i = 0; i < type->n_attrs && i < BG_MAX_ATTRS; i++) {
        int same = -1;
        for (int k = 0; k < n_names; k++)
            if (strcmp(names[k], type->attrs[i].name) == 0) same = k;
        if (same < 0) {
            same = n_names;
            names[n_names++] = type->attrs[i].name;
        }
        table_at[i] = same;
    }
    const char *id = find_attr(node, "id");
    char label[256];
    if (id)
        snprintf(label, sizeof label, "%s '%s'", kind_label(type), id);
    else
        snprintf(label, sizeof label, "%s", kind_label(type));
    read_attrs(load, node, label, names, n_names, values);
    check_empty(load, node, label);
    int line = node_line(node);
    if (!id) {
        load_error(load, BG_ERR_SCHEMA, line, "%s: missing attribute 'id'", label);
        load->structure_broken = 1;
        return;
    }
    if (!is_identifier_in(id, load->scoped))
        load_error(load, BG_ERR_NAME, line, "%s: '%s' is not a valid id (letters, digits, _)",
                   label, id);
    int index = g->n_elements;
    int put = bg_names_put(g->element_ids, id, index);
    if (put < 0) {
        load->nomem = 1;
        return;
    }
    if (put > 0) {
        int first = bg_names_get(g->element_ids, id);
        if (first != POISONED)
            load_error(load, BG_ERR_NAME, line,
                       "duplicate element id '%s' (first defined at line %d)", id,
                       g->elements[first].loc.line);
        load->structure_broken = 1;
        return;
    }
    if (grow(load, &g->elements, &load->cap_elements, index + 1, sizeof *g->elements) < 0 ||
        grow(load, &load->element_bad, &load->cap_element_bad, index + 1, 1) < 0)
        return;
    BgElement *el = &g->elements[index];
    memset(el, 0, sizeof *el);
    el->type = type;
    el->loc = (BgLoc){load->file, line};
    el->state = -1;
    for (int i = 0; i < BG_MAX_ATTRS; i++) el->attr[i] = EX_NONE;
    g->n_elements++;
    load->element_bad[index] = 0;
    el->id = copy_text(load, id);
    if (values[1]) el->label = copy_text(load, values[1]); /* names[1] is "label" */
    for (int i = 0; i < type->n_attrs && i < BG_MAX_ATTRS; i++) {
        const char *value = values[table_at[i]];
        if (!value) continue;
        el->attr_text[i] = copy_text(load, value);
        if (type->attrs[i].kind == BG_ATTR_NAME && !is_identifier_in(value, load->scoped)) {
            load_error(load, BG_ERR_NAME, line, "%s: attribute '%s': '%s' is not a valid name",
                       label, type->attrs[i].name, value);
            load->element_bad[index] = 1;
        }
    }
    if (!type->has_state) return;
    int state_slot = type_attr(type, "state");
    const char *state_name =
        state_slot >= 0 && el->attr_text[state_slot] ? el->attr_text[state_slot] : id;
    int state = add_state(load, state_name, BG_STATE_STORAGE, index, el->loc, NULL, NULL);
    if (state < 0) return;
    el = &g->elements[index];
    el->state = state;
    char hint[400] = "";
    if (state_slot < 0 || !el->attr_text[state_slot])
        snprintf(hint, sizeof hint,
                 "; the state of %s is named after its id unless state=\"...\" is given", label);
    if (is_identifier_in(state_name, load->scoped))
        declare_name(load, label, state_name, g->states[state].var, line, hint);
}

/* A signal (or output, or signal input port) whose value text is parsed in pass 2; returns
 * its var, or -1. */
static int add_signal(Load *load, const char *name, const char *value_text, BgLoc loc, int is_output)
{
    BgGraph *g = load->graph;
    int index = g->n_signals;
    if (grow(load, &g->signals, &load->cap_signals, index + 1, sizeof *g->signals) < 0 ||
        grow(load, &load->signal_text, &load->cap_signal_text, index + 1, sizeof(char *)) < 0)
        return -1;
    BgSignal *signal = &g->signals[index];
    *signal = (BgSignal){NULL, EX_NONE, loc, -1, is_output};
    g->n_signals++;
    signal->name = copy_text(load, name);
    load->signal_text[index] = value_text;
    return signal->var = add_var(load, BG_VAR_SIGNAL, index);
}

static void declare_object(Load *load, const xmlNode *node, ObjectKind kind)
{
    BgGraph *g = load->graph;
    const ObjectSpec *spec = &object_specs[kind];
    int n_names = 0;
    while (n_names < 4 && spec->attrs[n_names]) n_names++;
    const char *values[4];
    const char *ident = find_attr(node, spec->attrs[0]);
    char label[256];
    if (ident)
        snprintf(label, sizeof label, "%s '%s'", spec->tag, ident);
    else
        snprintf(label, sizeof label, "%s", spec->tag);
    read_attrs(load, node, label, spec->attrs, n_names, values);
    check_empty(load, node, label);
    int line = node_line(node);
    int missing = 0;
    for (int k = 0; k < n_names; k++) {
        if ((spec->required >> k & 1) && !values[k]) {
            load_error(load, BG_ERR_SCHEMA, line, "%s: missing attribute '%s'", label,
                       spec->attrs[k]);
            missing = 1;
        } else if ((spec->identifiers >> k & 1) && values[k] && k > 0 &&
                   !is_identifier_in(values[k], load->scoped)) {
            load_error(load, BG_ERR_NAME, line, "%s: attribute '%s': '%s' is not a valid id", label,
                       spec->attrs[k], values[k]);
            values[k] = NULL; /* reported: do not look it up as well */
            missing = 1;
        }
    }
    if (!values[0]) {
        if (kind == OBJ_BOND) load->structure_broken = 1;
        return;
    }
    BgLoc loc = {load->file, line};
    const char *name = values[0];

    if (kind == OBJ_PORT) {
        int given = !!values[A_ELEMENT] + !!values[A_PORT_VALUE] + !!values[A_DEFAULT];
        if (given != 1) {
            load_error(load, BG_ERR_SCHEMA, line,
                       "%s: give exactly one of 'element' (a power port), 'value' (a signal "
                       "output) or 'default' (a signal input)", label);
            return;
        }
        if (!load->port_names && !(load->port_names = bg_names_new())) {
            load->nomem = 1;
            return;
        }
        int put = bg_names_put(load->port_names, name, line);
        if (put < 0) load->nomem = 1;
        if (put != 0) {
            if (put > 0)
                load_error(load, BG_ERR_NAME, line, "duplicate port '%s' (first declared at line %d)",
                           name, bg_names_get(load->port_names, name));
            return;
        }
        if (!values[A_DEFAULT]) { /* power port or signal output: checked after the graph */
            if (grow(load, &load->ports, &load->cap_ports, load->n_ports + 1, sizeof *load->ports) < 0)
                return;
            load->ports[load->n_ports++] =
                (struct PortDecl){name, values[A_ELEMENT], values[A_PORT_VALUE], line};
            return;
        }
        /* a signal input: standalone, a signal with its default value */
        int var = add_signal(load, name, values[A_DEFAULT], loc, 0);
        if (var >= 0) declare_name(load, label, name, var, line, NULL);
        return;
    }

    if (kind == OBJ_BOND) {
        if (!is_identifier_in(name, load->scoped))
            load_error(load, BG_ERR_NAME, line, "%s: '%s' is not a valid id (letters, digits, _)",
                       label, name);
        if (missing) load->structure_broken = 1;
        int index = g->n_bonds;
        int put = bg_names_put(g->bond_ids, name, index);
        if (put < 0) {
            load->nomem = 1;
            return;
        }
        if (put > 0)
            load_error(load, BG_ERR_NAME, line, "duplicate bond id '%s' (first defined at line %d)",
                       name, g->bonds[bg_names_get(g->bond_ids, name)].loc.line);
        if (grow(load, &g->bonds, &load->cap_bonds, index + 1, sizeof *g->bonds) < 0 ||
            grow(load, &load->bond_ends, &load->cap_bond_text, index + 1, sizeof *load->bond_ends) <
                0)
            return;
        BgBond *bond = &g->bonds[index];
        *bond = (BgBond){NULL, -1, -1, loc, -1, -1, BG_STROKE_NONE};
        /* One block: "b1\0effort(b1)\0flow(b1)\0", so that bg_var_name can name the bond's
         * variables without a table of its own (see graph.c). */
        size_t length = strlen(name);
        bond->id = bg_malloc(3 * length + 20);
        if (!bond->id) {
            load->nomem = 1;
            return;
        }
        memcpy(bond->id, name, length + 1);
        snprintf(bond->id + length + 1, 2 * length + 19, "effort(%s)%cflow(%s)", name, '\0', name);
        load->bond_ends[index] = (BondEnds){values[A_FROM], values[A_TO]};
        g->n_bonds++;
        bond->effort_var = add_var(load, BG_VAR_EFFORT, index);
        bond->flow_var = add_var(load, BG_VAR_FLOW, index);
        return;
    }

    int var = -1;
    if (kind == OBJ_PARAMETER) {
        int index = g->n_params;
        if (grow(load, &g->params, &load->cap_params, index + 1, sizeof *g->params) < 0 ||
            grow(load, &load->param_text, &load->cap_param_text, index + 1, sizeof(char *)) < 0)
            return;
        BgParam *param = &g->params[index];
        *param = (BgParam){NULL, NULL, EX_NONE, loc, -1};
        g->n_params++;
        param->name = copy_text(load, name);
        param->unit = copy_text(load, values[A_UNIT]);
        load->param_text[index] = values[A_VALUE];
        var = param->var = add_var(load, BG_VAR_PARAM, index);
    } else if (kind == OBJ_SIGNAL || kind == OBJ_OUTPUT) {
        var = add_signal(load, name, values[A_VALUE], loc, kind == OBJ_OUTPUT);
    } else { /* OBJ_INTEGRAL */
        int index =
            add_state(load, name, BG_STATE_INTEGRAL, -1, loc, values[A_RATE], values[A_INIT]);
        if (index < 0) return;
        var = g->states[index].var;
    }
    if (var >= 0) declare_name(load, label, name, var, line, NULL);
}

/* An unknown tag: its id or name must not produce "unknown element" or "unknown name" again. */
static void poison(Load *load, const xmlNode *node)
{
    const char *id = find_attr(node, "id");
    const char *name = find_attr(node, "name");
    if (id && bg_names_put(load->graph->element_ids, id, POISONED) < 0) load->nomem = 1;
    if (name && bg_names_put(load->graph->names, name, POISONED) < 0) load->nomem = 1;
}

static void known_tags(char *out, size_t size)
{
    const char *names[64];
    int n = 0;
    for (int i = 0; i < bg_registry_count && n < 48; i++) names[n++] = bg_registry[i]->xml_name;
    for (int k = 0; k < OBJ_COUNT; k++) names[n++] = object_specs[k].tag;
    join_names(out, size, names, n);
}

static void declare_all(Load *load, const xmlNode *root)
{
    for (const xmlNode *node = root->children; node && !load->nomem; node = node->next) {
        if (node->type == XML_TEXT_NODE || node->type == XML_CDATA_SECTION_NODE) {
            if (!is_blank((const char *)node->content))
                load_error(load, BG_ERR_SCHEMA, node_line(node), "unexpected text in <bondgraph>");
            continue;
        }
        if (node->type == XML_ENTITY_REF_NODE) {
            load_error(load, BG_ERR_XML, node_line(root), "DTDs and entities are not allowed");
            continue;
        }
        if (node->type != XML_ELEMENT_NODE) continue; /* comments, processing instructions */
        const char *tag = (const char *)node->name;
        if (!node->ns) {
            const BgElementType *type = bg_registry_find(tag);
            if (type) {
                declare_element(load, node, type);
                continue;
            }
            int kind = 0;
            while (kind < OBJ_COUNT && strcmp(object_specs[kind].tag, tag) != 0) kind++;
            if (kind < OBJ_COUNT) {
                declare_object(load, node, (ObjectKind)kind);
                continue;
            }
        }
        char known[512];
        known_tags(known, sizeof known);
        if (node->ns && !node->ns->prefix)
            load_error(load, BG_ERR_SCHEMA, node_line(node),
                       "element <%s> is in namespace '%s'; bond-graph files use no namespace", tag,
                       node->ns->href ? (const char *)node->ns->href : "");
        else if (node->ns)
            load_error(load, BG_ERR_SCHEMA, node_line(node),
                       "unknown element type '%s:%s' (known: %s)", (const char *)node->ns->prefix,
                       tag, known);
        else
            load_error(load, BG_ERR_SCHEMA, node_line(node),
                       "unknown element type '%s' (known: %s)", tag, known);
        poison(load, node);
    }
}

/* ---- Expressions (pass 2) ------------------------------------------------------------------ */

typedef struct {
    Load *load;
    unsigned scope;
    const BgElementType *type; /* for the hint "(use MSe)"; NULL for the fixed objects */
    int rejected, silent;
    char why[256];
} Resolver;

static const char *var_kind_word(const BgGraph *g, int var)
{
    switch (g->vars[var].kind) {
    case BG_VAR_PARAM: return "parameter";
    case BG_VAR_STATE: return "state";
    case BG_VAR_SIGNAL: return g->signals[g->vars[var].index].is_output ? "output" : "signal";
    default: return "name";
    }
}

static void reject(Resolver *r, int hint, const char *fmt, ...) BG_PRINTF(3, 4);

/* Records why a name was refused; hint != 0 points from a plain type to its modulated
 * variant ("Se" allows less than "MSe") when there is one. */
static void reject(Resolver *r, int hint, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    vsnprintf(r->why, sizeof r->why, fmt, args);
    va_end(args);
    r->rejected = 1;
    if (!hint || !r->type) return;
    char modulated[32];
    snprintf(modulated, sizeof modulated, "M%s", r->type->xml_name);
    if (bg_registry_find(modulated)) {
        size_t length = strlen(r->why);
        snprintf(r->why + length, sizeof r->why - length, " (use %s)", modulated);
    }
}

static int resolve(void *user, const char *name, ExRefKind kind)
{
    Resolver *r = user;
    const BgGraph *g = r->load->graph;
    if (kind != EX_REF_NAME) {
        const char *word = kind == EX_REF_EFFORT ? "effort" : "flow";
        int bond = bg_names_get(g->bond_ids, name);
        if (bond < 0) {
            reject(r, 0, "unknown bond '%s' in %s(%s)", name, word, name);
            return -1;
        }
        if (!(r->scope & BG_SCOPE_BONDS)) {
            reject(r, 1, "%s(%s) is not allowed here", word, name);
            return -1;
        }
        return kind == EX_REF_EFFORT ? g->bonds[bond].effort_var : g->bonds[bond].flow_var;
    }
    if (r->scope & BG_SCOPE_PORT) {
        if (strcmp(name, "e") == 0) return g->var_port_effort;
        if (strcmp(name, "f") == 0) return g->var_port_flow;
    }
    if (strcmp(name, "t") == 0) {
        if (r->scope & BG_SCOPE_TIME) return g->var_time;
        reject(r, 1, "time 't' is not allowed here");
        return -1;
    }
    int var = bg_names_get(g->names, name);
    if (var == POISONED) {
        r->rejected = r->silent = 1;
        return -1;
    }
    if (var < 0) {
        /* otherwise the parser says it best ("expected '(' after function 'sin'") */
        if (strcmp(name, "e") == 0 || strcmp(name, "f") == 0)
            reject(r, 0, "unknown name '%s' (e and f are port variables only in R laws)", name);
        return -1;
    }
    unsigned need = 0;
    switch (g->vars[var].kind) {
    case BG_VAR_PARAM: need = BG_SCOPE_PARAMS; break;
    case BG_VAR_STATE: need = BG_SCOPE_STATES; break;
    case BG_VAR_SIGNAL: need = BG_SCOPE_SIGNALS; break;
    default: break;
    }
    if (!(r->scope & need)) {
        reject(r, 1, "%s '%s' is not allowed here", var_kind_word(g, var), name);
        return -1;
    }
    return var;
}

/* Parses text in scope; on failure reports "<where>: <why> (column N)" and returns EX_NONE. */
static ExNode parse_expr(Load *load, const char *text, unsigned scope, const BgElementType *type,
                         int line, const char *where)
{
    Resolver r = {load, scope, type, 0, 0, ""};
    ExError err = {0, ""};
    ExNode node = ex_parse(load->graph->pool, text, resolve, &r, &err);
    if (node != EX_NONE) return node;
    if (r.silent) {
        load->n_errors++; /* the poisoned declaration has been reported */
        return EX_NONE;
    }
    const char *why = r.rejected ? r.why : err.message[0] ? err.message : "bad expression";
    if (!r.rejected && strcmp(why, "out of memory") == 0) {
        load->nomem = 1;
        return EX_NONE;
    }
    BgStatus code = strncmp(why, "unknown", 7) == 0 ? BG_ERR_NAME : BG_ERR_EXPR;
    if (err.column > 0)
        load_error(load, code, line, "%s: %s (column %d)", where, why, err.column);
    else
        load_error(load, BG_ERR_EXPR, line, "%s: %s", where, why);
    return EX_NONE;
}

static void resolve_bonds(Load *load)
{
    BgGraph *g = load->graph;
    for (int b = 0; b < g->n_bonds; b++) {
        BgBond *bond = &g->bonds[b];
        const char *ends[2] = {load->bond_ends[b].from, load->bond_ends[b].to};
        int index[2] = {-1, -1};
        for (int k = 0; k < 2; k++) {
            if (!ends[k]) continue;
            index[k] = bg_names_get(g->element_ids, ends[k]);
            if (index[k] == POISONED) {
                load->structure_broken = 1;
                index[k] = -1;
            } else if (index[k] < 0) {
                load_error(load, BG_ERR_GRAPH, bond->loc.line, "bond '%s': unknown element '%s'",
                           bond->id, ends[k]);
                load->structure_broken = 1;
            }
        }
        if (index[0] >= 0 && index[0] == index[1]) {
            load_error(load, BG_ERR_GRAPH, bond->loc.line,
                       "bond '%s': connects element '%s' to itself", bond->id, ends[0]);
            load->structure_broken = 1;
            continue;
        }
        bond->tail = index[0];
        bond->head = index[1];
    }
}

static void parse_all(Load *load)
{
    BgGraph *g = load->graph;
    char where[300];
    for (int i = 0; i < g->n_params; i++) {
        BgParam *param = &g->params[i];
        if (!load->param_text[i]) continue;
        snprintf(where, sizeof where, "parameter '%s'", param->name);
        param->value =
            parse_expr(load, load->param_text[i], BG_SCOPE_PARAMS, NULL, param->loc.line, where);
    }
    for (int i = 0; i < g->n_signals; i++) {
        BgSignal *signal = &g->signals[i];
        if (!load->signal_text[i]) continue;
        snprintf(where, sizeof where, "%s '%s'", signal->is_output ? "output" : "signal",
                 signal->name);
        signal->value =
            parse_expr(load, load->signal_text[i], BG_SCOPE_ALL, NULL, signal->loc.line, where);
    }
    for (int e = 0; e < g->n_elements; e++) {
        BgElement *el = &g->elements[e];
        char label[256];
        bg_element_label(el, label, sizeof label);
        for (int i = 0; i < el->type->n_attrs && i < BG_MAX_ATTRS; i++) {
            const BgAttrSpec *spec = &el->type->attrs[i];
            if (spec->kind != BG_ATTR_EXPR || !el->attr_text[i]) continue;
            snprintf(where, sizeof where, "%s: attribute '%s'", label, spec->name);
            el->attr[i] =
                parse_expr(load, el->attr_text[i], spec->scope, el->type, el->loc.line, where);
            if (el->attr[i] == EX_NONE) load->element_bad[e] = 1;
        }
    }
    ExNode zero = ex_const(g->pool, 0);
    if (zero == EX_NONE) load->nomem = 1;
    for (int s = 0; s < g->n_states; s++) {
        BgState *state = &g->states[s];
        if (state->kind == BG_STATE_STORAGE) {
            const BgElement *el = &g->elements[state->element];
            int slot = type_attr(el->type, "init");
            state->init = slot >= 0 && el->attr_text[slot] ? el->attr[slot] : zero;
            continue;
        }
        const StateText *text = &load->state_text[s];
        if (text->rate) {
            snprintf(where, sizeof where, "integral '%s': attribute 'rate'", state->name);
            state->rate = parse_expr(load, text->rate, BG_SCOPE_ALL, NULL, state->loc.line, where);
        }
        state->init = zero;
        if (text->init) {
            snprintf(where, sizeof where, "integral '%s': attribute 'init'", state->name);
            state->init =
                parse_expr(load, text->init, BG_SCOPE_PARAMS, NULL, state->loc.line, where);
        }
    }
}

/* ---- Ports --------------------------------------------------------------------------------- */

static void build_ports(Load *load)
{
    BgGraph *g = load->graph;
    int *count = bg_calloc((size_t)g->n_elements + 1, sizeof *count);
    if (!count) {
        load->nomem = 1;
        return;
    }
    for (int b = 0; b < g->n_bonds; b++) {
        count[g->bonds[b].tail]++;
        count[g->bonds[b].head]++;
    }
    for (int e = 0; e < g->n_elements; e++) {
        if (!count[e]) continue;
        g->elements[e].ports = bg_malloc((size_t)count[e] * sizeof(int));
        if (!g->elements[e].ports) {
            load->nomem = 1;
            bg_free(count);
            return;
        }
    }
    for (int b = 0; b < g->n_bonds; b++) { /* file order */
        BgElement *tail = &g->elements[g->bonds[b].tail], *head = &g->elements[g->bonds[b].head];
        tail->ports[tail->n_ports++] = b;
        head->ports[head->n_ports++] = b;
    }
    bg_free(count);
    for (int e = 0; e < g->n_elements; e++) {
        BgElement *el = &g->elements[e];
        char label[256];
        bg_element_label(el, label, sizeof label);
        if (el->n_ports == 0) {
            load_error(load, BG_ERR_GRAPH, el->loc.line, "%s: has no bonds", label);
            continue;
        }
        if (el->type->ports == BG_PORTS_ONE && el->n_ports != 1) {
            load_error(load, BG_ERR_GRAPH, el->loc.line, "%s: needs exactly 1 bond, has %d", label,
                       el->n_ports);
        } else if (el->type->ports == BG_PORTS_THROUGH) {
            if (el->n_ports != 2) {
                load_error(load, BG_ERR_GRAPH, el->loc.line,
                           "%s: needs one bond in and one bond out, has %d bond%s", label,
                           el->n_ports, el->n_ports == 1 ? "" : "s");
                continue;
            }
            const BgBond *first = &g->bonds[el->ports[0]], *second = &g->bonds[el->ports[1]];
            int first_in = first->head == e, second_in = second->head == e;
            if (first_in == second_in) {
                load_error(load, BG_ERR_GRAPH, el->loc.line,
                           "%s: needs one bond in and one bond out; bonds %s and %s both point %s",
                           label, first->id, second->id, first_in ? "into it" : "out of it");
            } else if (!first_in) { /* port 0 is the bond pointing in */
                int swap = el->ports[0];
                el->ports[0] = el->ports[1];
                el->ports[1] = swap;
            }
        }
    }
}

/* ---- Dependency order ---------------------------------------------------------------------- */

typedef struct {
    Load *load;
    BgVarKind kind; /* the variables that count as dependencies */
    int *edges;
    int n_edges, cap_edges;
} Deps;

static void collect_dep(void *user, int var)
{
    Deps *deps = user;
    const BgGraph *g = deps->load->graph;
    if (var < 0 || var >= g->n_vars || g->vars[var].kind != deps->kind) return;
    if (grow(deps->load, &deps->edges, &deps->cap_edges, deps->n_edges + 1, sizeof(int)) < 0)
        return;
    deps->edges[deps->n_edges++] = g->vars[var].index;
}

/* Orders the n parameters or signals so that each comes after those it uses: an iterative
 * depth-first search in file order, which keeps the file order wherever it is already a valid
 * one. Reports every cycle it meets once. Returns the order (caller frees) or NULL. */
static int *dependency_order(Load *load, BgVarKind kind, int n, const ExNode *values,
                             const char *const *names, const char *const *words, const int *lines)
{
    BgGraph *g = load->graph;
    Deps deps = {load, kind, NULL, 0, 0};
    int *offset = bg_malloc(((size_t)n + 1) * sizeof(int));
    int *order = bg_malloc(((size_t)n + 1) * sizeof(int));
    int *stack = bg_malloc(((size_t)n + 1) * sizeof(int));
    int *next = bg_malloc(((size_t)n + 1) * sizeof(int));  /* per node: next edge to follow */
    int *depth = bg_malloc(((size_t)n + 1) * sizeof(int)); /* per node: position on the stack */
    /* per node: 0 new, 1 on the stack, 2 done; plus 4 once it is in a reported cycle */
    unsigned char *color = bg_calloc((size_t)n + 1, 1);
    if (!offset || !order || !stack || !next || !depth || !color) load->nomem = 1;
    for (int i = 0; i < n && !load->nomem; i++) {
        offset[i] = deps.n_edges;
        if (values[i] != EX_NONE && ex_visit_vars(g->pool, values[i], collect_dep, &deps) < 0)
            load->nomem = 1;
    }
    if (load->nomem) goto fail;
    offset[n] = deps.n_edges;

    int n_order = 0;
    for (int start = 0; start < n; start++) {
        if (color[start] & 3) continue;
        int top = 0;
        stack[top++] = start;
        color[start] = (unsigned char)((color[start] & 4) | 1);
        next[start] = offset[start];
        depth[start] = 0;
        while (top > 0) {
            int node = stack[top - 1];
            if (next[node] < offset[node + 1]) {
                int dep = deps.edges[next[node]++];
                if ((color[dep] & 3) == 0) {
                    color[dep] = (unsigned char)((color[dep] & 4) | 1);
                    next[dep] = offset[dep];
                    depth[dep] = top;
                    stack[top++] = dep;
                } else if ((color[dep] & 3) == 1 && !(color[dep] & 4)) {
                    /* a cycle: stack[depth[dep]] .. stack[top-1], then back to dep */
                    BgBuf path = {0};
                    int from = depth[dep], length = top - from;
                    for (int k = from; k < top; k++) color[stack[k]] |= 4;
                    for (int k = from; k < top; k++) {
                        if (length > MAX_CYCLE_NAMES && k - from == MAX_CYCLE_NAMES - 2) {
                            bg_buf_append(&path, "... -> ");
                            k = top - 2;
                            continue;
                        }
                        bg_buf_printf(&path, "%s -> ", names[stack[k]]);
                    }
                    bg_buf_append(&path, names[dep]);
                    char *text = bg_buf_take(&path);
                    if (!text) load->nomem = 1;
                    load_error(load, BG_ERR_EXPR, lines[dep],
                               "%s '%s': defined in terms of itself (%s)", words[dep], names[dep],
                               text ? text : "");
                    bg_free(text);
                }
            } else {
                color[node] = (unsigned char)((color[node] & 4) | 2);
                order[n_order++] = node;
                top--;
            }
        }
    }
    bg_free(deps.edges);
    bg_free(offset);
    bg_free(stack);
    bg_free(next);
    bg_free(depth);
    bg_free(color);
    return order;
fail:
    bg_free(deps.edges);
    bg_free(offset);
    bg_free(order);
    bg_free(stack);
    bg_free(next);
    bg_free(depth);
    bg_free(color);
    return NULL;
}

static void order_params(Load *load)
{
    BgGraph *g = load->graph;
    int n = g->n_params;
    ExNode *values = bg_malloc(((size_t)n + 1) * sizeof *values);
    const char **names = bg_malloc(((size_t)n + 1) * sizeof *names);
    const char **words = bg_malloc(((size_t)n + 1) * sizeof *words);
    int *lines = bg_malloc(((size_t)n + 1) * sizeof *lines);
    if (values && names && words && lines) {
        for (int i = 0; i < n; i++) {
            values[i] = g->params[i].value;
            names[i] = g->params[i].name;
            words[i] = "parameter";
            lines[i] = g->params[i].loc.line;
        }
        g->param_order = dependency_order(load, BG_VAR_PARAM, n, values, names, words, lines);
    } else {
        load->nomem = 1;
    }
    bg_free(values);
    bg_free(names);
    bg_free(words);
    bg_free(lines);
}

static void order_signals(Load *load)
{
    BgGraph *g = load->graph;
    int n = g->n_signals;
    ExNode *values = bg_malloc(((size_t)n + 1) * sizeof *values);
    const char **names = bg_malloc(((size_t)n + 1) * sizeof *names);
    const char **words = bg_malloc(((size_t)n + 1) * sizeof *words);
    int *lines = bg_malloc(((size_t)n + 1) * sizeof *lines);
    BgSignal *sorted = bg_malloc(((size_t)n + 1) * sizeof *sorted);
    int *order = NULL;
    if (values && names && words && lines && sorted) {
        for (int i = 0; i < n; i++) {
            values[i] = g->signals[i].value;
            names[i] = g->signals[i].name;
            words[i] = g->signals[i].is_output ? "output" : "signal";
            lines[i] = g->signals[i].loc.line;
        }
        order = dependency_order(load, BG_VAR_SIGNAL, n, values, names, words, lines);
    } else {
        load->nomem = 1;
    }
    if (order) {
        for (int k = 0; k < n; k++) {
            sorted[k] = g->signals[order[k]];
            g->vars[sorted[k].var].index = k;
        }
        bg_free(g->signals);
        g->signals = sorted;
        load->cap_signals = n + 1;
        sorted = NULL;
    }
    bg_free(order);
    bg_free(sorted);
    bg_free(values);
    bg_free(names);
    bg_free(words);
    bg_free(lines);
}

/* ---- Schema -------------------------------------------------------------------------------- */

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
    for (int k = 0; k < OBJ_COUNT; k++)
        bg_buf_printf(&buf, "          <ref name=\"object.%s\"/>\n", object_specs[k].tag);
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
    for (int k = 0; k < OBJ_COUNT; k++) {
        const ObjectSpec *spec = &object_specs[k];
        append_comment(&buf, "  ", spec->tag, spec->help);
        bg_buf_printf(&buf, "  <define name=\"object.%s\">\n    <element name=\"%s\">\n", spec->tag,
                      spec->tag);
        for (int a = 0; a < 4 && spec->attrs[a]; a++)
            append_attr(&buf, spec->attrs[a], !(spec->required >> a & 1),
                        spec->identifiers >> a & 1);
        bg_buf_append(&buf, "    </element>\n  </define>\n");
    }
    bg_buf_append(&buf, "</grammar>\n");
    return bg_buf_take(&buf);
}

static void validate(Load *load, xmlDocPtr doc)
{
    char *schema = bg_schema_text();
    if (!schema) {
        load->nomem = 1;
        return;
    }
    load->n_xml_errors = 0;
    xmlRelaxNGParserCtxtPtr parser = xmlRelaxNGNewMemParserCtxt(schema, (int)strlen(schema));
    xmlRelaxNGPtr rng = NULL;
    if (parser) {
        xmlRelaxNGSetParserStructuredErrors(parser, on_schema_error, load);
        rng = xmlRelaxNGParse(parser);
        xmlRelaxNGFreeParserCtxt(parser);
    }
    if (!rng) {
        load_error(load, BG_ERR_SCHEMA, 0, "internal error: the generated schema does not parse");
        bg_free(schema);
        return;
    }
    xmlRelaxNGValidCtxtPtr valid = xmlRelaxNGNewValidCtxt(rng);
    if (valid) {
        xmlRelaxNGSetValidStructuredErrors(valid, on_schema_error, load);
        int status = xmlRelaxNGValidateDoc(valid, doc);
        if (status != 0 && load->n_errors == 0)
            load_error(load, BG_ERR_SCHEMA, 0, "not a valid bond-graph file");
        xmlRelaxNGFreeValidCtxt(valid);
    } else {
        load->nomem = 1;
    }
    xmlRelaxNGFree(rng);
    bg_free(schema);
}

/* ---- The whole load ------------------------------------------------------------------------ */

static void run_checks(Load *load)
{
    BgGraph *g = load->graph;
    for (int e = 0; e < g->n_elements; e++) {
        const BgElement *el = &g->elements[e];
        if (!el->type->check || load->element_bad[e]) continue;
        if (el->type->check(g, el, load->diags) != 0) load->n_errors++;
    }
}

/* A power port names a one-port stand-in (what the port does when nothing is connected); a
 * signal output's value must be a valid expression of the graph. */
static void check_ports(Load *load)
{
    BgGraph *g = load->graph;
    for (int i = 0; i < load->n_ports; i++)
        for (int k = 0; k < i; k++)
            if (load->ports[i].element && load->ports[k].element &&
                strcmp(load->ports[i].element, load->ports[k].element) == 0)
                load_error(load, BG_ERR_GRAPH, load->ports[i].line,
                           "port '%s': element '%s' is already the stand-in of port '%s' (line %d)",
                           load->ports[i].name, load->ports[i].element, load->ports[k].name,
                           load->ports[k].line);
    for (int i = 0; i < load->n_ports; i++) {
        const struct PortDecl *port = &load->ports[i];
        char where[300];
        snprintf(where, sizeof where, "port '%s'", port->name);
        if (port->value) {
            parse_expr(load, port->value, BG_SCOPE_ALL, NULL, port->line, where);
            continue;
        }
        int element = bg_names_get(g->element_ids, port->element);
        if (element == POISONED) continue;
        if (element < 0) {
            load_error(load, BG_ERR_GRAPH, port->line, "%s: unknown element '%s'", where, port->element);
            continue;
        }
        const BgElement *el = &g->elements[element];
        if (el->type->ports != BG_PORTS_ONE) {
            char label[160];
            load_error(load, BG_ERR_GRAPH, port->line,
                       "%s: its stand-in %s must be a one-port element (Se, Sf, MSe, MSf, I, C, R)",
                       where, bg_element_label(el, label, sizeof label));
        }
    }
}

static void build(Load *load, xmlDocPtr doc)
{
    BgGraph *g = load->graph;
    xmlNodePtr root = xmlDocGetRootElement(doc);
    if (!root) {
        load_error(load, BG_ERR_SCHEMA, 0, "the document has no root element");
        return;
    }
    if (root->ns && !root->ns->prefix && strcmp((const char *)root->name, "bondgraph") == 0) {
        load_error(load, BG_ERR_SCHEMA, node_line(root),
                   "<bondgraph> is in namespace '%s'; bond-graph files use no namespace",
                   root->ns->href ? (const char *)root->ns->href : "");
        return;
    }
    if (root->ns || strcmp((const char *)root->name, "bondgraph") != 0) {
        load_error(load, BG_ERR_SCHEMA, node_line(root),
                   "root element is <%s%s%s>, expected <bondgraph>",
                   root->ns && root->ns->prefix ? (const char *)root->ns->prefix : "",
                   root->ns && root->ns->prefix ? ":" : "", (const char *)root->name);
        return;
    }
    static const char *const root_attrs[] = {"name"};
    const char *graph_name;
    read_attrs(load, root, "bondgraph", root_attrs, 1, &graph_name);
    g->name = copy_text(load, graph_name);

    g->pool = ex_pool_new();
    g->names = bg_names_new();
    g->element_ids = bg_names_new();
    g->bond_ids = bg_names_new();
    if (!g->pool || !g->names || !g->element_ids || !g->bond_ids) {
        load->nomem = 1;
        return;
    }
    g->var_time = add_var(load, BG_VAR_TIME, 0);
    declare_all(load, root);
    g->var_port_effort = add_var(load, BG_VAR_PORT_EFFORT, 0);
    g->var_port_flow = add_var(load, BG_VAR_PORT_FLOW, 0);
    if (load->nomem) return;
    if (load->n_errors == 0) {
        validate(load, doc); /* the backstop for whatever the walk above did not catch */
        if (load->n_errors > 0 || load->nomem) return;
    }
    resolve_bonds(load);
    parse_all(load);
    if (load->nomem) return;
    if (!load->structure_broken) build_ports(load);
    if (load->nomem) return;
    if (!load->structure_broken) check_ports(load);
    if (load->nomem) return;
    order_params(load);
    if (load->nomem) return;
    order_signals(load);
    if (load->nomem) return;
    if (!load->structure_broken) run_checks(load);
}

/* How load_text reads its text: a file that may be a composite, the flattening of one (names
 * may be scoped), or a plain file for sure. */
enum { LOAD_ANY, LOAD_FLATTENED, LOAD_PLAIN };

static BgGraph *load_text(const char *text, size_t length, const char *name, BgDiags *diags,
                          const BgIncludeStack *stack, int mode);

/* Points every object of a graph loaded from flattened text back at its own file and line. */
static int relocate_graph(BgGraph *g, BgFlat *flat)
{
    /* the graph keeps copies of the file names its objects point at (the flat text may serve
     * another load, as a child of a composition does) */
    g->files = bg_calloc((size_t)flat->n_files + 1, sizeof(char *));
    if (!g->files) return -1;
    for (int i = 0; i < flat->n_files; i++) {
        if (!(g->files[i] = bg_strdup(flat->files[i]))) return -1;
        g->n_files = i + 1;
    }
#define RELOCATE(loc)                                                                        \
    do {                                                                                     \
        if ((loc).line > 0 && (loc).line <= flat->n_lines) {                                 \
            (loc).file = g->files[flat->line_file[(loc).line]];                              \
            (loc).line = flat->line_number[(loc).line];                                      \
        }                                                                                    \
    } while (0)
    for (int i = 0; i < g->n_elements; i++) RELOCATE(g->elements[i].loc);
    for (int i = 0; i < g->n_bonds; i++) RELOCATE(g->bonds[i].loc);
    for (int i = 0; i < g->n_params; i++) RELOCATE(g->params[i].loc);
    for (int i = 0; i < g->n_signals; i++) RELOCATE(g->signals[i].loc);
    for (int i = 0; i < g->n_states; i++) RELOCATE(g->states[i].loc);
#undef RELOCATE
    return 0;
}

/* A composite: flatten it, load the flat text, and put every place back where it came from. */
static BgGraph *load_composite(const char *text, size_t length, const char *name, BgDiags *diags,
                               const BgIncludeStack *stack)
{
    BgFlat flat;
    int status = bg_compose_flatten(text, length, name, diags, stack, &flat);
    if (status > 0) return load_text(text, length, name, diags, stack, LOAD_PLAIN);
    if (status < 0) return NULL;
    BgGraph *g = bg_load_flat(&flat, name, diags, stack);
    bg_flat_free(&flat);
    return g;
}

BgGraph *bg_load_flat(BgFlat *flat, const char *name, BgDiags *diags, const BgIncludeStack *stack)
{
    if (!flat->composite) return load_text(flat->text, flat->length, name, diags, stack, LOAD_PLAIN);
    int first = bg_diags_count(diags);
    BgGraph *g = load_text(flat->text, flat->length, name, diags, stack, LOAD_FLATTENED);
    bg_diags_relocate(diags, first, name, flat);
    if (g && relocate_graph(g, flat) < 0) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, name, 0, STAGE, "out of memory");
        bg_graph_free(g);
        return NULL;
    }
    return g;
}

BgGraph *bg_graph_load_memory(const char *text, size_t length, const char *name, BgDiags *diags)
{
    return load_text(text, length, name, diags, NULL, LOAD_ANY);
}

static BgGraph *load_text(const char *text, size_t length, const char *name, BgDiags *diags,
                          const BgIncludeStack *stack, int mode)
{
    if (text && mode == LOAD_ANY && length <= (size_t)INT32_MAX && bg_compose_is_composite(text, length))
        return load_composite(text, length, name ? name : "<memory>", diags, stack);
    Load load = {0};
    load.diags = diags;
    load.scoped = mode == LOAD_FLATTENED;
    load.stack = stack;
    BgGraph *g = bg_calloc(1, sizeof *g);
    if (!g) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, name, 0, STAGE, "out of memory");
        return NULL;
    }
    g->var_time = g->var_port_effort = g->var_port_flow = g->var_rate0 = g->var_cj = -1;
    g->causality_status = BG_OK;
    g->file = bg_strdup(name ? name : "<memory>");
    if (!g->file) {
        bg_free(g);
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, name, 0, STAGE, "out of memory");
        return NULL;
    }
    load.graph = g;
    load.file = g->file;
    if (!text) {
        load_error(&load, BG_ERR_USAGE, 0, "no text given");
    } else if (length > (size_t)INT32_MAX) {
        load_error(&load, BG_ERR_IO, 0, "file too large (%zu bytes)", length);
    } else {
        xmlInitParser();
        /* libxml2 must not print: its global channels point at us for the duration. */
        xmlGenericErrorFunc old_generic = xmlGenericError;
        void *old_generic_context = xmlGenericErrorContext;
        xmlStructuredErrorFunc old_structured = xmlStructuredError;
        void *old_structured_context = xmlStructuredErrorContext;
        xmlSetGenericErrorFunc(&load, on_generic_error);
        xmlSetStructuredErrorFunc(&load, on_global_error);

        xmlDocPtr doc = parse_xml(&load, text, (int)length);
        if (doc) build(&load, doc);
        xmlFreeDoc(doc);

        xmlSetGenericErrorFunc(old_generic_context, old_generic);
        xmlSetStructuredErrorFunc(old_structured_context, old_structured);
        xmlResetLastError(); /* libxml2 keeps a copy of the last error: give it back now */
    }
    char *generic = bg_buf_take(&load.generic);
    if (generic && *generic) {
        char trimmed[512];
        trim_copy(trimmed, sizeof trimmed, generic);
        bg_diag_add(diags, BG_WARNING, BG_ERR_XML, load.file, 0, STAGE, "libxml2: %s", trimmed);
    }
    bg_free(generic);
    if (load.nomem) load_error(&load, BG_ERR_NOMEM, 0, "out of memory");
    bg_free(load.param_text);
    bg_free(load.signal_text);
    bg_free(load.state_text);
    bg_free(load.bond_ends);
    bg_free(load.element_bad);
    bg_free(load.ports);
    bg_names_free(load.port_names);
    if (load.n_errors > 0) {
        bg_graph_free(g);
        return NULL;
    }
    return g;
}

/* Reads a whole file with the library's allocator; NULL with a diagnostic on failure. */
static char *read_file(const char *path, size_t *length_out, BgDiags *diags)
{
    if (!path) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_USAGE, NULL, 0, STAGE, "no file name given");
        return NULL;
    }
    FILE *file = fopen(path, "rb");
    if (!file) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_IO, path, 0, STAGE, "cannot open file: %s",
                    strerror(errno));
        return NULL;
    }
    /* only regular files, and not beyond what the parser takes: /dev/zero, a FIFO or a
     * directory must not eat memory or block */
    struct stat info;
    if (fstat(fileno(file), &info) != 0 || !S_ISREG(info.st_mode) || info.st_size > (off_t)INT32_MAX) {
        int is_regular = fstat(fileno(file), &info) == 0 && S_ISREG(info.st_mode);
        fclose(file);
        bg_diag_add(diags, BG_ERROR, BG_ERR_IO, path, 0, STAGE, "cannot read file: %s",
                    is_regular ? "larger than 2 GiB" : "not a regular file");
        return NULL;
    }
    char *text = NULL;
    size_t length = 0, capacity = 0;
    int failed = 0;
    for (;;) {
        if (length + 65536 + 1 > capacity) {
            size_t grown_capacity = capacity ? capacity * 2 : 65536 * 2;
            char *grown = bg_realloc(text, grown_capacity);
            if (!grown) {
                failed = 1;
                break;
            }
            text = grown;
            capacity = grown_capacity;
        }
        size_t got = fread(text + length, 1, capacity - length - 1, file);
        length += got;
        if (got == 0) break;
        if (length > (size_t)INT32_MAX) { /* it grew while we read */
            failed = 1;
            break;
        }
    }
    int read_error = ferror(file);
    int saved_errno = errno;
    fclose(file);
    if (failed) {
        bg_free(text);
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, path, 0, STAGE, "out of memory");
        return NULL;
    }
    if (read_error) {
        bg_free(text);
        bg_diag_add(diags, BG_ERROR, BG_ERR_IO, path, 0, STAGE, "cannot read file: %s",
                    strerror(saved_errno));
        return NULL;
    }
    *length_out = length;
    return text;
}

BgGraph *bg_load_path(const char *path, BgDiags *diags, const BgIncludeStack *stack)
{
    size_t length = 0;
    char *text = read_file(path, &length, diags);
    if (!text) return NULL;
    BgGraph *graph = load_text(text, length, path, diags, stack, LOAD_ANY);
    bg_free(text);
    return graph;
}

BgGraph *bg_graph_load(const char *path, BgDiags *diags)
{
    return bg_load_path(path, diags, NULL);
}

int bg_flatten_path(const char *path, BgDiags *diags, const BgIncludeStack *stack, BgFlat *out)
{
    memset(out, 0, sizeof *out);
    size_t length = 0;
    char *text = read_file(path, &length, diags);
    if (!text) return -1;
    if (bg_compose_is_composite(text, length)) {
        int status = bg_compose_flatten(text, length, path, diags, stack, out);
        if (status <= 0) {
            bg_free(text);
            return status;
        }
        /* no <instance> after all (a comment said it): a plain file */
    }
    /* a plain graph is its own flat text, every line from itself */
    int n_lines = 1;
    for (size_t i = 0; i < length; i++) n_lines += text[i] == '\n';
    out->text = text;
    out->length = length;
    text[length] = '\0';
    out->n_lines = n_lines;
    out->line_file = bg_calloc((size_t)n_lines + 1, sizeof(int));
    out->line_number = bg_calloc((size_t)n_lines + 1, sizeof(int));
    out->files = bg_calloc(1, sizeof(char *));
    if (!out->line_file || !out->line_number || !out->files || !(out->files[0] = bg_strdup(path))) {
        bg_flat_free(out);
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, path, 0, STAGE, "out of memory");
        return -1;
    }
    out->n_files = 1;
    for (int line = 0; line <= n_lines; line++) out->line_number[line] = line;
    return 0;
}
