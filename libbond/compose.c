/* Composition: a graph built from instances of other graphs, connected at their ports.
 *
 * A composite file holds <instance name="board" file="fig2.xml"> elements (with <set> children
 * that override the instance's parameters by expressions of the composite's own parameters) and
 * <connect from="ctl.torso" to="board.torso"/> elements, besides ordinary parameters, signals
 * and outputs. It is flattened into one plain bond-graph document, which the ordinary loader
 * then reads: every name and id of an instance gets the instance's name in front
 * ("board.alpha1"), a connected power port's stand-in element disappears and its bond is fused
 * with the other side's, a connected signal input takes the other side's value. So causality,
 * equations, simulation and rendering all see one flat graph, and the dotted names keep the
 * instance structure for display.
 *
 * Every line of the flattened text remembers the file and line it came from, so diagnostics of
 * later stages still point into the right file. A child is loaded on its own first, so its own
 * mistakes are reported against its own file.
 */
#define _XOPEN_SOURCE 700 /* realpath */
#include <errno.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include <libxml/parser.h>
#include <libxml/tree.h>

#include "internal.h"

#define STAGE "load"
#define MAX_PORTS 64
#define MAX_NESTING 32 /* compositions inside compositions */

typedef enum { PORT_POWER, PORT_SIGNAL_OUT, PORT_SIGNAL_IN } PortKind;

typedef struct {
    const char *name;
    PortKind kind;
    const char *element;  /* power: the stand-in element */
    const char *bond;     /* power: its one bond */
    const char *inner;    /* power: the element at the bond's other end */
    int power_in;         /* power: the bond points from the stand-in into the graph */
    const char *value;    /* signal out: expression; signal in: default */
    int connected_line;   /* 0 while unconnected */
    int peer_instance, peer_port;
} Port;

typedef struct {
    const char *name;
    const char *file_attr;
    int line;
    BgFlat flat;       /* the child, flattened */
    xmlDocPtr doc;     /* parsed flat.text */
    Port ports[MAX_PORTS];
    int n_ports;
    BgNameMap *params; /* the child's parameter names */
    BgNameMap *fused;  /* child bond id -> index into Compose.fused_ids */
} Instance;

typedef struct {
    const char *file;
    BgDiags *diags;
    int failed, nomem;
    Instance *instances;
    int n_instances;
    BgNameMap *instance_ids;
    char **fused_ids; /* full id of each fused bond */
    int n_fused, cap_fused;
    BgBuf text;
    int line;          /* lines written to text */
    BgFlat *out;
    int cap_map;
} Compose;

static void compose_error(Compose *c, int line, const char *fmt, ...) BG_PRINTF(3, 4);

static void compose_error(Compose *c, int line, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    bg_diag_vadd(c->diags, BG_ERROR, BG_ERR_GRAPH, c->file, line, STAGE, fmt, args);
    va_end(args);
    c->failed = 1;
}

void bg_flat_free(BgFlat *flat)
{
    if (!flat) return;
    bg_free(flat->text);
    bg_free(flat->line_file);
    bg_free(flat->line_number);
    for (int i = 0; i < flat->n_files; i++) bg_free(flat->files[i]);
    bg_free(flat->files);
    memset(flat, 0, sizeof *flat);
}

static const char *attr(const xmlNode *node, const char *name)
{
    for (const xmlAttr *a = node->properties; a; a = a->next)
        if (strcmp((const char *)a->name, name) == 0 && a->children && a->children->content)
            return (const char *)a->children->content;
    return NULL;
}

static int node_line(const xmlNode *node)
{
    long line = xmlGetLineNo(node);
    return line > 0 && line < INT_MAX ? (int)line : 0;
}

int bg_compose_is_composite(const char *text, size_t length)
{
    /* a cheap look before any parsing: plain graphs (the common and the huge case) never
     * mention <instance */
    static const char needle[] = "<instance";
    size_t n = sizeof needle - 1;
    for (size_t i = 0; i + n <= length; i++)
        if (text[i] == '<' && memcmp(text + i, needle, n) == 0) return 1;
    return 0;
}

/* ---- Writing the flattened document ---- */

static int add_file(BgFlat *flat, const char *file)
{
    char **files = bg_realloc(flat->files, (size_t)(flat->n_files + 1) * sizeof *files);
    if (!files) return -1;
    flat->files = files;
    files[flat->n_files] = bg_strdup(file);
    if (!files[flat->n_files]) return -1;
    return flat->n_files++;
}

/* Ends the current line of text, remembering where it came from. */
static void end_line(Compose *c, int file_index, int line)
{
    bg_buf_append(&c->text, "\n");
    c->line++;
    if (bg_grow(&c->out->line_file, &c->cap_map, c->line + 1, sizeof(int)) < 0) {
        c->nomem = 1;
        return;
    }
    int cap = c->cap_map;
    int *numbers = bg_realloc(c->out->line_number, (size_t)cap * sizeof(int));
    if (!numbers) {
        c->nomem = 1;
        return;
    }
    c->out->line_number = numbers;
    c->out->line_file[c->line] = file_index;
    c->out->line_number[c->line] = line;
    c->out->n_lines = c->line;
}

static void put_escaped(BgBuf *buf, const char *text)
{
    char one[2] = {0, 0};
    for (const char *p = text; *p; p++) {
        switch (*p) {
        case '&': bg_buf_append(buf, "&amp;"); break;
        case '<': bg_buf_append(buf, "&lt;"); break;
        case '>': bg_buf_append(buf, "&gt;"); break;
        case '"': bg_buf_append(buf, "&quot;"); break;
        default: one[0] = *p; bg_buf_append(buf, one);
        }
    }
}

static void put_attr(BgBuf *buf, const char *name, const char *value)
{
    bg_buf_printf(buf, " %s=\"", name);
    put_escaped(buf, value);
    bg_buf_append(buf, "\"");
}

static int is_name_start(char ch)
{
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || ch == '_';
}

static int is_name_char(char ch)
{
    return is_name_start(ch) || (ch >= '0' && ch <= '9') || ch == '.';
}

/* The renamed form of a bond id of instance `inst`: fused bonds take their shared id. */
static void put_bond_name(Compose *c, BgBuf *buf, const Instance *inst, const char *bond, size_t n)
{
    char *id = bg_malloc(n + 1);
    if (!id) {
        c->nomem = 1;
        return;
    }
    memcpy(id, bond, n);
    id[n] = '\0';
    int fused = bg_names_get(inst->fused, id);
    if (fused >= 0) bg_buf_append(buf, c->fused_ids[fused]);
    else bg_buf_printf(buf, "%s.%s", inst->name, id);
    bg_free(id);
}

/* Copies an expression with every name of the instance prefixed: names not followed by '('
 * (functions keep theirs), except t and pi, and e and f in R laws; the argument of effort()
 * and flow() is a bond id. The child loaded cleanly, so every other name is one of its own. */
static void put_renamed(Compose *c, BgBuf *buf, const Instance *inst, const char *text, int port_vars)
{
    const char *p = text;
    while (*p) {
        if (!is_name_start(*p) || (p > text && (is_name_char(p[-1]) || (p[-1] >= '0' && p[-1] <= '9')))) {
            /* not a name (or the tail of a number like 1e5) */
            char one[2] = {*p, 0};
            if (*p == '&' || *p == '<' || *p == '>' || *p == '"') put_escaped(buf, one);
            else bg_buf_append(buf, one);
            p++;
            continue;
        }
        const char *start = p;
        while (is_name_char(*p)) p++;
        size_t n = (size_t)(p - start);
        const char *after = p;
        while (*after == ' ' || *after == '\t') after++;
        int is_call = *after == '(';
        if (is_call && ((n == 6 && memcmp(start, "effort", 6) == 0) || (n == 4 && memcmp(start, "flow", 4) == 0))) {
            bg_buf_printf(buf, "%.*s(", (int)n, start);
            const char *arg = after + 1;
            while (*arg == ' ') arg++;
            const char *arg_end = arg;
            while (is_name_char(*arg_end)) arg_end++;
            put_bond_name(c, buf, inst, arg, (size_t)(arg_end - arg));
            p = arg_end;
            continue;
        }
        int keep = is_call || (n == 1 && *start == 't') || (n == 2 && memcmp(start, "pi", 2) == 0) ||
                   (port_vars && n == 1 && (*start == 'e' || *start == 'f'));
        if (keep) bg_buf_printf(buf, "%.*s", (int)n, start);
        else bg_buf_printf(buf, "%s.%.*s", inst->name, (int)n, start);
    }
}

static void put_renamed_attr(Compose *c, const Instance *inst, const char *name, const char *value, int port_vars)
{
    bg_buf_printf(&c->text, " %s=\"", name);
    put_renamed(c, &c->text, inst, value, port_vars);
    bg_buf_append(&c->text, "\"");
}

/* ---- Reading an instance ---- */

static Port *find_port(Instance *inst, const char *name)
{
    for (int i = 0; i < inst->n_ports; i++)
        if (strcmp(inst->ports[i].name, name) == 0) return &inst->ports[i];
    return NULL;
}

static void read_ports(Compose *c, Instance *inst)
{
    xmlNode *root = xmlDocGetRootElement(inst->doc);
    for (xmlNode *node = root ? root->children : NULL; node; node = node->next) {
        if (node->type != XML_ELEMENT_NODE || strcmp((const char *)node->name, "port") != 0) continue;
        if (inst->n_ports >= MAX_PORTS) {
            compose_error(c, inst->line, "instance '%s': more than %d ports", inst->name, MAX_PORTS);
            return;
        }
        Port *port = &inst->ports[inst->n_ports++];
        memset(port, 0, sizeof *port);
        port->name = attr(node, "name");
        port->peer_instance = port->peer_port = -1;
        if ((port->element = attr(node, "element"))) port->kind = PORT_POWER;
        else if ((port->value = attr(node, "value"))) port->kind = PORT_SIGNAL_OUT;
        else {
            port->kind = PORT_SIGNAL_IN;
            port->value = attr(node, "default");
        }
        if (port->kind != PORT_POWER) continue;
        for (xmlNode *b = root->children; b; b = b->next) {
            if (b->type != XML_ELEMENT_NODE || strcmp((const char *)b->name, "bond") != 0) continue;
            const char *from = attr(b, "from"), *to = attr(b, "to");
            if (from && strcmp(from, port->element) == 0) {
                port->bond = attr(b, "id");
                port->inner = to;
                port->power_in = 1;
            } else if (to && strcmp(to, port->element) == 0) {
                port->bond = attr(b, "id");
                port->inner = from;
                port->power_in = 0;
            }
        }
    }
}

static int collect_param(void *user, const char *name)
{
    return bg_names_put(user, name, 0) < 0 ? -1 : 0;
}

/* Loads the instance's file: on its own first (its errors are its own), then flattened. */
static void read_instance(Compose *c, Instance *inst, const BgIncludeStack *stack)
{
    char path[PATH_MAX];
    const char *slash = strrchr(c->file, '/');
    if (inst->file_attr[0] == '/' || !slash)
        snprintf(path, sizeof path, "%s", inst->file_attr);
    else
        snprintf(path, sizeof path, "%.*s/%s", (int)(slash - c->file), c->file, inst->file_attr);
    char real[PATH_MAX];
    if (!realpath(path, real)) {
        compose_error(c, inst->line, "instance '%s': cannot open '%s': %s", inst->name, path,
                      strerror(errno));
        return;
    }
    for (const BgIncludeStack *s = stack; s; s = s->parent)
        if (strcmp(s->path, real) == 0) {
            compose_error(c, inst->line, "instance '%s': '%s' includes itself (include cycle)",
                          inst->name, path);
            return;
        }
    int depth = 0;
    for (const BgIncludeStack *s = stack; s; s = s->parent) depth++;
    if (depth >= MAX_NESTING) {
        compose_error(c, inst->line, "instance '%s': compositions nested deeper than %d",
                      inst->name, MAX_NESTING);
        return;
    }
    /* flattened once, then loaded once from the flat text: each file of a deep nesting is read
     * a bounded number of times (loading the child by path and flattening it again would
     * double the work at every level) */
    BgIncludeStack here = {real, stack};
    if (bg_flatten_path(path, c->diags, &here, &inst->flat) < 0) {
        compose_error(c, inst->line, "instance '%s': '%s' has errors (see above)", inst->name, path);
        return;
    }
    BgGraph *child = bg_load_flat(&inst->flat, path, c->diags, &here);
    if (!child) {
        compose_error(c, inst->line, "instance '%s': '%s' has errors (see above)", inst->name, path);
        return;
    }
    inst->params = bg_names_new();
    inst->fused = bg_names_new();
    if (!inst->params || !inst->fused) c->nomem = 1;
    for (int i = 0; i < child->n_params && !c->nomem; i++)
        if (collect_param(inst->params, child->params[i].name) < 0) c->nomem = 1;
    bg_graph_free(child);
    inst->doc = xmlReadMemory(inst->flat.text, (int)strlen(inst->flat.text), path, NULL,
                              XML_PARSE_NONET | XML_PARSE_NOBLANKS | XML_PARSE_NOERROR |
                                  XML_PARSE_NOWARNING | XML_PARSE_BIG_LINES);
    if (!inst->doc) {
        c->nomem = 1;
        return;
    }
    read_ports(c, inst);
}

/* ---- Connections ---- */

/* Splits "inst.port" into an instance and its port; reports what is wrong. */
static int endpoint(Compose *c, const char *text, int line, int *instance, Port **port)
{
    const char *dot = text ? strchr(text, '.') : NULL;
    if (!dot) {
        compose_error(c, line, "connect: '%s' is not of the form instance.port", text ? text : "");
        return -1;
    }
    char *name = bg_malloc((size_t)(dot - text) + 1);
    if (!name) {
        c->nomem = 1;
        return -1;
    }
    memcpy(name, text, (size_t)(dot - text));
    name[dot - text] = '\0';
    *instance = bg_names_get(c->instance_ids, name);
    if (*instance < 0) compose_error(c, line, "connect: unknown instance '%s' in '%s'", name, text);
    bg_free(name);
    if (*instance < 0) return -1;
    Instance *inst = &c->instances[*instance];
    if (!inst->doc) return -1; /* its file failed: already reported */
    *port = find_port(inst, dot + 1);
    if (!*port) {
        char list[512] = "";
        for (int i = 0; i < inst->n_ports; i++)
            snprintf(list + strlen(list), sizeof list - strlen(list), "%s%s", i ? ", " : "",
                     inst->ports[i].name);
        compose_error(c, line, "connect: instance '%s' has no port '%s' (ports: %s)", inst->name, dot + 1,
                      inst->n_ports ? list : "none");
        return -1;
    }
    if ((*port)->connected_line) {
        compose_error(c, line, "connect: port '%s' is already connected (line %d)", text,
                      (*port)->connected_line);
        return -1;
    }
    return 0;
}

static const char *kind_word(PortKind kind)
{
    return kind == PORT_POWER ? "a power port" : kind == PORT_SIGNAL_OUT ? "a signal output" : "a signal input";
}

static void connect_ports(Compose *c, const xmlNode *node)
{
    int line = node_line(node);
    const char *from = attr(node, "from"), *to = attr(node, "to");
    int ia, ib;
    Port *a, *b;
    if (endpoint(c, from, line, &ia, &a) < 0 || endpoint(c, to, line, &ib, &b) < 0) return;
    if (ia == ib && a == b) {
        compose_error(c, line, "connect: '%s' is connected to itself", from);
        return;
    }
    if ((a->kind == PORT_POWER) != (b->kind == PORT_POWER)) {
        compose_error(c, line, "connect: '%s' is %s and '%s' is %s; a power port connects only to a power port",
                      from, kind_word(a->kind), to, kind_word(b->kind));
        return;
    }
    if (a->kind == PORT_POWER) {
        if (!a->bond || !b->bond) {
            compose_error(c, line, "connect: power port '%s' has no bond", a->bond ? to : from);
            return;
        }
        if (a->power_in == b->power_in) {
            compose_error(c, line, "connect: power ports '%s' and '%s' both %s; one must give "
                          "power out and the other take it in", from, to,
                          a->power_in ? "take power in" : "give power out");
            return;
        }
        /* the fused bond keeps the id of the side power flows into */
        Instance *in_inst = &c->instances[a->power_in ? ia : ib];
        Port *in = a->power_in ? a : b, *out = a->power_in ? b : a;
        Instance *out_inst = &c->instances[a->power_in ? ib : ia];
        if (bg_grow(&c->fused_ids, &c->cap_fused, c->n_fused + 1, sizeof(char *)) < 0) {
            c->nomem = 1;
            return;
        }
        c->fused_ids[c->n_fused] = bg_strprintf("%s.%s", in_inst->name, in->bond);
        if (!c->fused_ids[c->n_fused] || bg_names_put(in_inst->fused, in->bond, c->n_fused) < 0 ||
            bg_names_put(out_inst->fused, out->bond, c->n_fused) < 0) {
            c->nomem = 1;
            return;
        }
        c->n_fused++;
    } else if (a->kind == b->kind) {
        compose_error(c, line, "connect: '%s' and '%s' are both %ss", from, to,
                      a->kind == PORT_SIGNAL_OUT ? "signal output" : "signal input");
        return;
    }
    a->connected_line = b->connected_line = line;
    a->peer_instance = ib;
    a->peer_port = (int)(b - c->instances[ib].ports);
    b->peer_instance = ia;
    b->peer_port = (int)(a - c->instances[ia].ports);
}

/* ---- Emitting ---- */

static int is_stand_in(const Instance *inst, const char *element)
{
    for (int i = 0; i < inst->n_ports; i++)
        if (inst->ports[i].kind == PORT_POWER && inst->ports[i].connected_line &&
            strcmp(inst->ports[i].element, element) == 0)
            return 1;
    return 0;
}

static const Port *connected_bond(const Instance *inst, const char *bond)
{
    for (int i = 0; i < inst->n_ports; i++)
        if (inst->ports[i].kind == PORT_POWER && inst->ports[i].connected_line && inst->ports[i].bond &&
            strcmp(inst->ports[i].bond, bond) == 0)
            return &inst->ports[i];
    return NULL;
}

/* The value of a <set name=...> override of this instance, if any. */
static const char *override(const xmlNode *instance_node, const char *param)
{
    for (const xmlNode *s = instance_node->children; s; s = s->next)
        if (s->type == XML_ELEMENT_NODE && strcmp((const char *)s->name, "set") == 0) {
            const char *name = attr(s, "name");
            if (name && strcmp(name, param) == 0) return attr(s, "value");
        }
    return NULL;
}

static void emit_instance(Compose *c, Instance *inst, const xmlNode *instance_node, int first_file)
{
    xmlNode *root = xmlDocGetRootElement(inst->doc);
    for (xmlNode *node = root ? root->children : NULL; node && !c->nomem; node = node->next) {
        if (node->type != XML_ELEMENT_NODE) continue;
        const char *tag = (const char *)node->name;
        int src_line = node_line(node);
        int file_index = first_file, line = src_line;
        if (src_line > 0 && src_line <= inst->flat.n_lines) {
            file_index = first_file + inst->flat.line_file[src_line];
            line = inst->flat.line_number[src_line];
        }
        BgBuf *t = &c->text;
        const BgElementType *type = bg_registry_find(tag);
        if (strcmp(tag, "parameter") == 0) {
            const char *name = attr(node, "name"), *value = attr(node, "value"), *unit = attr(node, "unit");
            const char *given = override(instance_node, name);
            bg_buf_printf(t, "  <parameter name=\"%s.%s\"", inst->name, name);
            if (given) put_attr(t, "value", given); /* the composite's own scope */
            else put_renamed_attr(c, inst, "value", value, 0);
            if (unit) put_attr(t, "unit", unit);
            bg_buf_append(t, "/>");
        } else if (strcmp(tag, "signal") == 0 || strcmp(tag, "output") == 0) {
            bg_buf_printf(t, "  <%s name=\"%s.%s\"", tag, inst->name, attr(node, "name"));
            put_renamed_attr(c, inst, "value", attr(node, "value"), 0);
            bg_buf_append(t, "/>");
        } else if (strcmp(tag, "integral") == 0) {
            bg_buf_printf(t, "  <integral name=\"%s.%s\"", inst->name, attr(node, "name"));
            put_renamed_attr(c, inst, "rate", attr(node, "rate"), 0);
            if (attr(node, "init")) put_renamed_attr(c, inst, "init", attr(node, "init"), 0);
            bg_buf_append(t, "/>");
        } else if (strcmp(tag, "bond") == 0) {
            const char *id = attr(node, "id");
            const Port *port = connected_bond(inst, id);
            if (port && !port->power_in) continue; /* the side power flows into writes the fused bond */
            if (port) {
                const Instance *peer = &c->instances[port->peer_instance];
                const Port *other = &peer->ports[port->peer_port];
                bg_buf_printf(t, "  <bond id=\"%s.%s\" from=\"%s.%s\" to=\"%s.%s\"/>", inst->name, id,
                              peer->name, other->inner, inst->name, port->inner);
            } else {
                bg_buf_printf(t, "  <bond id=\"%s.%s\" from=\"%s.%s\" to=\"%s.%s\"/>", inst->name, id,
                              inst->name, attr(node, "from"), inst->name, attr(node, "to"));
            }
        } else if (strcmp(tag, "port") == 0) {
            const Port *port = find_port(inst, attr(node, "name"));
            if (!port || port->kind != PORT_SIGNAL_IN) continue;
            bg_buf_printf(t, "  <signal name=\"%s.%s\"", inst->name, port->name);
            if (port->connected_line) {
                const Instance *peer = &c->instances[port->peer_instance];
                put_renamed_attr(c, peer, "value", peer->ports[port->peer_port].value, 0);
            } else {
                put_renamed_attr(c, inst, "value", port->value ? port->value : "0", 0);
            }
            bg_buf_append(t, "/>");
        } else if (type) {
            const char *id = attr(node, "id");
            if (is_stand_in(inst, id)) continue;
            bg_buf_printf(t, "  <%s id=\"%s.%s\"", tag, inst->name, id);
            int has_state_attr = 0;
            for (const xmlAttr *a = node->properties; a; a = a->next) {
                const char *name = (const char *)a->name;
                const char *value = a->children && a->children->content ? (const char *)a->children->content : "";
                if (strcmp(name, "id") == 0) continue;
                int slot = bg_type_attr_index(type, name);
                if (slot < 0) { /* label */
                    put_attr(t, name, value);
                    continue;
                }
                const BgAttrSpec *spec = &type->attrs[slot];
                if (spec->kind == BG_ATTR_NAME) {
                    bg_buf_printf(t, " %s=\"%s.%s\"", name, inst->name, value);
                    has_state_attr = has_state_attr || strcmp(name, "state") == 0;
                } else if (spec->kind == BG_ATTR_EXPR) {
                    put_renamed_attr(c, inst, name, value, (spec->scope & BG_SCOPE_PORT) != 0);
                } else {
                    put_attr(t, name, value);
                }
            }
            if (type->has_state && !has_state_attr) bg_buf_printf(t, " state=\"%s.%s\"", inst->name, id);
            bg_buf_append(t, "/>");
        } else {
            continue;
        }
        end_line(c, file_index, line);
    }
}

/* Copies a node of the composite itself (parameters, signals, ...) as written. */
static void emit_own(Compose *c, const xmlNode *node)
{
    xmlBufferPtr buffer = xmlBufferCreate();
    if (!buffer) {
        c->nomem = 1;
        return;
    }
    xmlNodeDump(buffer, node->doc, (xmlNode *)node, 0, 0);
    bg_buf_append(&c->text, "  ");
    /* one line per node: line breaks inside attribute values would shift the map */
    for (const xmlChar *p = xmlBufferContent(buffer); *p; p++) {
        char one[2] = {*p == '\n' ? ' ' : (char)*p, 0};
        bg_buf_append(&c->text, one);
    }
    xmlBufferFree(buffer);
    end_line(c, 0, node_line(node));
}

static int composite_tag(const char *tag)
{
    return strcmp(tag, "instance") == 0 || strcmp(tag, "connect") == 0;
}

int bg_compose_flatten(const char *text, size_t length, const char *file, BgDiags *diags,
                       const BgIncludeStack *stack, BgFlat *out)
{
    memset(out, 0, sizeof *out);
    Compose c = {.file = file, .diags = diags, .out = out};
    xmlDocPtr doc = xmlReadMemory(text, (int)length, file, NULL,
                                  XML_PARSE_NONET | XML_PARSE_NOBLANKS | XML_PARSE_NOERROR |
                                      XML_PARSE_NOWARNING | XML_PARSE_BIG_LINES);
    xmlNode *root = doc ? xmlDocGetRootElement(doc) : NULL;
    int n_instance_elements = 0;
    for (xmlNode *node = root ? root->children : NULL; node; node = node->next)
        if (node->type == XML_ELEMENT_NODE && strcmp((const char *)node->name, "instance") == 0)
            n_instance_elements++;
    /* not a composite after all, or broken: the plain loader says what is wrong, with lines */
    if (!root || doc->intSubset || doc->extSubset || n_instance_elements == 0) {
        xmlFreeDoc(doc);
        return 1;
    }
    c.instance_ids = bg_names_new();
    if (!c.instance_ids || add_file(out, file) < 0) c.nomem = 1;
    /* the composite itself heads the include chain, so a file that includes itself is caught
     * at once */
    char self[PATH_MAX];
    BgIncludeStack here = {self, stack};
    if (realpath(file, self)) {
        int listed = 0;
        for (const BgIncludeStack *s = stack; s; s = s->parent) listed |= strcmp(s->path, self) == 0;
        if (!listed) stack = &here;
    }

    /* instances first: their ports must be known before connections are checked */
    int n = 0;
    for (xmlNode *node = root->children; node; node = node->next)
        if (node->type == XML_ELEMENT_NODE && strcmp((const char *)node->name, "instance") == 0) n++;
    c.instances = bg_calloc((size_t)n + 1, sizeof *c.instances);
    (void)n_instance_elements;
    if (!c.instances) c.nomem = 1;
    for (xmlNode *node = root->children; node && !c.nomem; node = node->next) {
        if (node->type != XML_ELEMENT_NODE || strcmp((const char *)node->name, "instance") != 0) continue;
        Instance *inst = &c.instances[c.n_instances];
        inst->name = attr(node, "name");
        inst->file_attr = attr(node, "file");
        inst->line = node_line(node);
        if (!inst->name || !inst->file_attr) {
            compose_error(&c, inst->line, "instance: needs attributes 'name' and 'file'");
            continue;
        }
        int valid = is_name_start(inst->name[0]);
        for (const char *p = inst->name; *p && valid; p++) valid = is_name_start(*p) || (*p >= '0' && *p <= '9');
        if (!valid) {
            compose_error(&c, inst->line, "instance '%s': not a valid name (letters, digits, _)", inst->name);
            continue;
        }
        int put = bg_names_put(c.instance_ids, inst->name, c.n_instances);
        if (put < 0) c.nomem = 1;
        if (put > 0) {
            compose_error(&c, inst->line, "duplicate instance name '%s'", inst->name);
            continue;
        }
        c.n_instances++;
        read_instance(&c, inst, stack);
        for (const xmlNode *s = node->children; s && inst->params; s = s->next) {
            if (s->type != XML_ELEMENT_NODE) continue;
            const char *name = attr(s, "name");
            if (strcmp((const char *)s->name, "set") != 0 || !name || !attr(s, "value"))
                compose_error(&c, node_line(s), "instance '%s': expected <set name=\"...\" value=\"...\"/>", inst->name);
            else if (bg_names_get(inst->params, name) < 0)
                compose_error(&c, node_line(s), "instance '%s': %s has no parameter '%s'", inst->name,
                              inst->file_attr, name);
        }
    }
    for (xmlNode *node = root->children; node && !c.nomem; node = node->next)
        if (node->type == XML_ELEMENT_NODE && strcmp((const char *)node->name, "connect") == 0)
            connect_ports(&c, node);

    if (!c.failed && !c.nomem) {
        const char *name = attr(root, "name");
        bg_buf_append(&c.text, "<bondgraph");
        if (name) put_attr(&c.text, "name", name);
        bg_buf_append(&c.text, ">");
        end_line(&c, 0, node_line(root));
        for (xmlNode *node = root->children; node && !c.nomem; node = node->next)
            if (node->type == XML_ELEMENT_NODE && !composite_tag((const char *)node->name) &&
                strcmp((const char *)node->name, "output") != 0 && strcmp((const char *)node->name, "signal") != 0)
                emit_own(&c, node);
        int instance_index = 0;
        for (xmlNode *node = root->children; node && !c.nomem; node = node->next) {
            if (node->type != XML_ELEMENT_NODE || strcmp((const char *)node->name, "instance") != 0) continue;
            if (instance_index >= c.n_instances) break;
            Instance *inst = &c.instances[instance_index++];
            int first_file = out->n_files;
            for (int f = 0; f < inst->flat.n_files && !c.nomem; f++)
                if (add_file(out, inst->flat.files[f]) < 0) c.nomem = 1;
            emit_instance(&c, inst, node, first_file);
        }
        /* the composite's own signals last: they may read any instance's names */
        for (xmlNode *node = root->children; node && !c.nomem; node = node->next)
            if (node->type == XML_ELEMENT_NODE && (strcmp((const char *)node->name, "output") == 0 ||
                                                   strcmp((const char *)node->name, "signal") == 0))
                emit_own(&c, node);
        bg_buf_append(&c.text, "</bondgraph>");
        end_line(&c, 0, 0);
    }
    if (c.nomem) bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, file, 0, STAGE, "out of memory");
    int status = c.failed || c.nomem ? -1 : 0;
    char *flat_text = bg_buf_take(&c.text);
    if (status == 0 && !flat_text) status = -1;
    out->text = flat_text;
    out->length = flat_text ? strlen(flat_text) : 0;
    out->composite = 1;
    for (int i = 0; i < c.n_instances; i++) {
        bg_flat_free(&c.instances[i].flat);
        xmlFreeDoc(c.instances[i].doc);
        bg_names_free(c.instances[i].params);
        bg_names_free(c.instances[i].fused);
    }
    for (int i = 0; i < c.n_fused; i++) bg_free(c.fused_ids[i]);
    bg_free(c.fused_ids);
    bg_free(c.instances);
    bg_names_free(c.instance_ids);
    xmlFreeDoc(doc);
    if (status < 0) bg_flat_free(out);
    return status;
}
