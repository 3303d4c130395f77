/* The graph builder's private structures: shared by build.c (the API of bond.h), compose.c
 * (instances and connections) and load.c (the XML reader, which calls the API). */
#ifndef BG_BUILD_H
#define BG_BUILD_H

#include "internal.h"

#define BG_POISONED (-2) /* value in a name map: declared by a rejected object */
#define BG_RECENT 8       /* elements remembered for the bonds that follow them */
#define BG_SHORT_TEXT 16  /* attribute texts shorter than this are shared when equal */
#define BG_SHORT_SLOTS 256

/* A unit given to a signal, an output or an integral: its name, the unit, where. */
typedef struct {
    const char *name, *unit; /* kept by the build */
    BgLoc loc;
} BgUnitDecl;

/* The fixed objects of the file format and their attributes (the elements have theirs in
 * the registry). attrs[0] identifies the object in messages. */
typedef enum {
    BG_OBJ_PARAMETER,
    BG_OBJ_SIGNAL,
    BG_OBJ_OUTPUT,
    BG_OBJ_INTEGRAL,
    BG_OBJ_BOND,
    BG_OBJ_PORT,
    BG_OBJ_INSTANCE,
    BG_OBJ_SET, /* only inside <instance> */
    BG_OBJ_CONNECT,
    BG_OBJ_FIELD,
    BG_OBJ_FIELD_PORT, /* only inside <field> */
    BG_OBJ_TABLE,
    BG_OBJ_COUNT
} BgObjectKind;

typedef struct {
    const char *tag;
    const char *attrs[4];
    unsigned required;    /* bit k: attrs[k] is required */
    unsigned identifiers; /* bit k: attrs[k] must be an identifier */
    const char *help;
} BgObjectSpec;

extern const BgObjectSpec bg_object_specs[BG_OBJ_COUNT];
/* "Se, Sf, ..., parameter, ...": the tags <bondgraph> may hold, for messages. */
void bg_known_tags(char *out, size_t size);
/* names[0], names[1], ... joined by ", " into out (cut at size). */
void bg_join_names(char *out, size_t size, const char *const *names, int n);

typedef struct {
    const char *rate, *init;
} BgStateText;

typedef struct {
    int bond, end;    /* end 0: from (tail), 1: to (head) */
    const char *name; /* an element not known when the bond was added */
} BgPendingEnd;

typedef struct {
    const char *name;
    BgPortKind kind;
    const char *text; /* element, value or default */
    BgLoc loc;
    int signal;       /* signal input: its signal */
} BgPortDecl;

/* A <table>: its points x1 y1 x2 y2 ... (x increasing), for table(NAME, x) (table.c). */
typedef struct BgTableDecl {
    const char *name;
    double *xy;
    int n_points;
    BgLoc loc;
    struct BgTableDecl *next;
} BgTableDecl;

typedef struct BgInstance BgInstance; /* compose.c */

/* What composition adds to finishing and freeing a build. bg_graph_finish materialises the
 * instances in two steps: their objects and names first, then (once the names are frozen)
 * their expressions; errors go into the build. compose.c sets the hooks when a graph first
 * records an instance or a connection, so that the builder, which composition is built on,
 * never calls it by name. */
typedef struct {
    void (*declare)(BgGraph *g);
    void (*copy)(BgGraph *g);
    void (*release)(BgBuild *b);
    /* A power port of the graph that re-exports an instance's ("mass.drive"): the element
     * standing in for it, -1 when text names no instance (an element of the graph, then), -2
     * after reporting what is wrong. what names the port in messages. */
    int (*stand_in)(BgGraph *g, const char *text, const char *what, BgLoc loc);
} BgComposeOps;
typedef struct BgOverride BgOverride;
typedef struct BgConnection BgConnection;

struct BgBuild {
    BgDiags *diags;
    const BgComposeOps *compose; /* NULL while the graph has no instance nor connection */
    BgArena *arena; /* texts needed only until finish */
    BgLoc place;    /* of the objects being added */
    int scoped;     /* names may be scoped (board.alpha1): objects copied from instances */
    /* The build's errors are the load-stage errors it finds in diags, read back from the
     * list (bg_build_errors), so that every error takes the one path of bg_error_at. */
    BgDiags *own_diags; /* the list when the caller gave none */
    BgTally errors;     /* load-stage errors since the build began */
    int nomem;
    /* Set when a bond end or an element is missing: port counts and the types' checks would
     * only repeat the problem in other words. */
    int structure_broken;

    int cap_elements, cap_bonds, cap_params, cap_signals, cap_states, cap_vars;
    const char **param_text;  /* per parameter */
    const char **signal_text; /* per signal */
    BgStateText *state_text;  /* per state (integrals) */
    BgPendingEnd *pending_ends; /* bond ends that name elements added later */
    int n_pending_ends, cap_pending_ends;
    int cap_param_text, cap_signal_text, cap_state_text;
    unsigned char *element_bad; /* per element: an attribute failed; skip its check */
    int cap_element_bad;

    BgPortDecl *ports;
    int n_ports, cap_ports;
    BgTableDecl *tables; /* in the build's arena, latest first */
    BgUnitDecl *units;   /* units declared for signals, outputs and integrals (the unit check) */
    int n_units, cap_units;
    BgNameMap *port_names;

    const char *name_is_kept; /* a name bg_build_add_state may take as it is */
    int recent[BG_RECENT];    /* the last elements added, for end_now */
    unsigned n_recent;
    char *short_texts[BG_SHORT_SLOTS];   /* recent short attribute texts, for sharing (keep_short) */

    char **file_names; /* graph->files' keys by index */
    int n_file_names, cap_file_names;

    /* composition (compose.c) */
    int n_own_signals; /* signals added before the instances' copies (0: no instances) */
    int instances_declared;
    /* names added twice, found when the maps are frozen, reported in file order */
    struct BgDuplicate {
        int kind; /* 0 element id, 1 name, 2 bond id */
        int first, again;
    } *duplicates;
    int n_duplicates, cap_duplicates;
    BgInstance *instances;
    int n_instances, cap_instances;
    BgNameMap *instance_names;
    BgOverride *overrides;
    int n_overrides, cap_overrides;
    BgConnection *connections;
    int n_connections, cap_connections;
};

/* build.c */
/* The errors the build has reported so far, and the code of its first or of its latest
 * (BG_OK when there is none). */
int bg_build_errors(BgBuild *b);
BgStatus bg_build_error_code(BgBuild *b, int latest);
int bg_build_add_var(BgGraph *g, BgVarKind kind, int index);
char *bg_build_keep(BgGraph *g, const char *text); /* a copy in the graph's arena */
const char *bg_build_file(BgGraph *g, const char *file);
int bg_build_add_state(BgGraph *g, const char *name, BgStateKind kind, int element, BgLoc loc);
int bg_build_add_signal(BgGraph *g, const char *name, const char *value_text, BgLoc loc,
                        int is_output);
int bg_build_add_param(BgGraph *g, const char *name, const char *value_text, const char *unit,
                       BgLoc loc);
int bg_build_new_element(BgGraph *g, const BgElementType *type, const char *id, BgLoc loc);
int bg_build_new_bond(BgGraph *g, const char *id, int tail, int head, BgLoc loc);
/* What a message calls the text being parsed: kind 'name'[: attribute 'attr']; formatted
 * only when there is a message. */
typedef struct {
    const char *kind, *name, *attr;
} BgWhere;
const char *bg_where_text(BgWhere where, char *buf, size_t size);
ExNode bg_build_parse(BgGraph *g, const char *text, unsigned scope, const BgElementType *type,
                      BgLoc loc, BgWhere where);
void bg_build_free(BgBuild *build);
/* An object that could not be declared: its id and name must not be reported as unknown. */
void bg_build_poison(BgGraph *g, const char *id, const char *name);

/* table.c: the table declared as name, or NULL. */
const BgTableDecl *bg_build_table(const BgBuild *b, const char *name);

/* compose.c */
/* bg_graph_add_instance, with part NULL for a part that failed to load (reported already)
 * and source naming the part in messages. */
BgStatus bg_compose_add_instance(BgGraph *g, const char *name, const BgGraph *part,
                                 const char *source);

#endif
