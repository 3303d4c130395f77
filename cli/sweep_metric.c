/* sweep_metric.c: `bond sweep --metric NAME=EXPR`, numbers over a run's trajectory.
 *
 * EXPR is rewritten before it is parsed: each aggregate call, final(e) ... at(T, e), becomes a
 * variable of the outer expression, and its e an expression of the row (the columns, then the
 * parameters), parsed by libbond's own parser. The rows go through one tape of every
 * aggregate's e; each aggregate keeps a running value (the last, the largest, a trapezoidal
 * sum), and the outer expressions are evaluated once, at the end. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/expr.h"
#include "cli.h"
#include "sweep.h"

typedef enum { AGG_FINAL, AGG_INITIAL, AGG_MAX, AGG_MIN, AGG_MEAN, AGG_INTEGRAL, AGG_AT } AggKind;

static const struct {
    const char *name;
    AggKind kind;
    int n_args;
} aggregate_names[] = {{"final", AGG_FINAL, 1},   {"initial", AGG_INITIAL, 1},
                       {"max", AGG_MAX, 1},       {"min", AGG_MIN, 1},
                       {"mean", AGG_MEAN, 1},     {"integral", AGG_INTEGRAL, 1},
                       {"at", AGG_AT, 2}};

typedef struct {
    AggKind kind;
    double at_time; /* AGG_AT's T */
    /* the run so far */
    double value;             /* the last (final), the first (initial), the extreme, the sum */
    double last_t, last_value; /* the previous row's, for the sums and at() */
    double first_t;
    long rows;
} Aggregate;

struct SweepMetrics {
    ExPool *pool;
    int n_metrics;
    char **names;
    ExNode *outer; /* per metric: of the aggregates (vars 0 ..) and the parameters after them */
    int n_aggregates, aggregate_capacity;
    Aggregate *aggregates;
    ExNode *inner; /* per aggregate: of the row's columns and the parameters after them */
    ExTape *tape;
    double *scratch, *inner_values;
    int n_columns, n_params;
    double *row_vars;   /* a row's columns, then the parameters */
    double *outer_vars; /* the aggregates' values, then the parameters */
};

/* ---- Names ---- */

typedef struct {
    const BgModel *model;
    const char *const *param_names;
    int n_params, n_columns;
    int offset;    /* the first parameter's variable */
    int n_before;  /* the outer expression's aggregates (outer: "__aggK" -> K), or -1: a row */
} Names;

static int resolve(void *user, const char *name, ExRefKind kind)
{
    const Names *names = user;
    if (kind != EX_REF_NAME) return -1;
    if (names->n_before < 0) {
        for (int c = 0; c < names->n_columns; c++)
            if (strcmp(bg_model_column_name(names->model, c), name) == 0) return c;
    } else if (strncmp(name, "__agg", 5) == 0) {
        int k = atoi(name + 5);
        if (k >= 0 && k < names->n_before) return k;
        return -1;
    }
    for (int p = 0; p < names->n_params; p++)
        if (strcmp(names->param_names[p], name) == 0) return names->offset + p;
    return -1;
}

static int is_name_char(char c)
{
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           c == '_' || c == '.';
}

/* ---- The rewriting ---- */

typedef struct {
    char *text;
    size_t length, capacity;
    int failed;
} Out;

static void out_add(Out *out, const char *text, size_t n)
{
    if (out->failed) return;
    if (out->length + n + 1 > out->capacity) {
        size_t capacity = out->capacity ? out->capacity : 128;
        while (capacity < out->length + n + 1) capacity *= 2;
        char *grown = realloc(out->text, capacity);
        if (!grown) {
            out->failed = 1;
            return;
        }
        out->text = grown;
        out->capacity = capacity;
    }
    memcpy(out->text + out->length, text, n);
    out->length += n;
    out->text[out->length] = '\0';
}

/* The aggregate named at text[0 .. length), or -1. */
static int aggregate_of(const char *text, size_t length)
{
    for (size_t a = 0; a < sizeof aggregate_names / sizeof aggregate_names[0]; a++)
        if (strlen(aggregate_names[a].name) == length &&
            strncmp(aggregate_names[a].name, text, length) == 0)
            return (int)a;
    return -1;
}

/* After the '(' at text[open]: the index of its ')' and of up to 2 top-level commas (n_commas
 * may exceed 2). -1 when it is not closed. */
static long close_of(const char *text, size_t open, long *commas, int *n_commas)
{
    int depth = 0;
    *n_commas = 0;
    for (size_t i = open + 1; text[i]; i++) {
        if (text[i] == '(') depth++;
        else if (text[i] == ')' && depth-- == 0) return (long)i;
        else if (text[i] == ',' && depth == 0 && (*n_commas)++ < 2) commas[*n_commas - 1] = (long)i;
    }
    return -1;
}

/* 1 if text[0 .. n) calls an aggregate (with its own count of arguments). */
static int has_aggregate(const char *text, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        if (!is_name_char(text[i]) || (i > 0 && is_name_char(text[i - 1]))) continue;
        size_t length = 0;
        while (i + length < n && is_name_char(text[i + length])) length++;
        size_t j = i + length;
        while (j < n && text[j] == ' ') j++;
        int a = aggregate_of(text + i, length);
        if (a >= 0 && j < n && text[j] == '(') {
            long commas[2];
            int n_commas;
            char *copy = strndup(text, n);
            long close = copy ? close_of(copy, j, commas, &n_commas) : -1;
            free(copy);
            if (close >= 0 && n_commas + 1 == aggregate_names[a].n_args) return 1;
        }
        i += length ? length - 1 : 0;
    }
    return 0;
}

/* A row expression text[0 .. n) parsed. EX_NONE with why. */
static ExNode parse_part(SweepMetrics *m, const char *text, size_t n, Names *names,
                         const char *metric, char *why, size_t why_size)
{
    char *part = strndup(text, n);
    if (!part) {
        snprintf(why, why_size, "out of memory");
        return EX_NONE;
    }
    ExError err = {0};
    ExNode node = ex_parse(m->pool, part, resolve, names, &err);
    if (node == EX_NONE)
        snprintf(why, why_size, "--metric %s: '%s': %s (column %d)", metric, part, err.message,
                 err.column);
    free(part);
    return node;
}

/* The outer text of metric, its aggregates registered. NULL with why. */
static char *rewrite(SweepMetrics *m, const char *metric, const char *text, Names *row_names,
                     char *why, size_t why_size)
{
    Out out = {0};
    out_add(&out, "", 0);
    for (size_t i = 0; text[i];) {
        if (!is_name_char(text[i]) || (i > 0 && is_name_char(text[i - 1]))) {
            out_add(&out, text + i, 1);
            i++;
            continue;
        }
        size_t length = 0;
        while (is_name_char(text[i + length])) length++;
        size_t j = i + length;
        while (text[j] == ' ') j++;
        int a = aggregate_of(text + i, length);
        long commas[2], close = -1;
        int n_commas = 0;
        if (a >= 0 && text[j] == '(') close = close_of(text, j, commas, &n_commas);
        if (a < 0 || close < 0 || n_commas + 1 != aggregate_names[a].n_args) {
            out_add(&out, text + i, length); /* a name, or max(a, b) */
            i += length;
            continue;
        }
        /* the aggregate's expression: its only argument, or at()'s second */
        size_t start = aggregate_names[a].n_args == 2 ? (size_t)commas[0] + 1 : j + 1;
        if (has_aggregate(text + start, (size_t)close - start)) {
            snprintf(why, why_size, "--metric %s: %s(...) holds another aggregate (they do not "
                     "nest)", metric, aggregate_names[a].name);
            free(out.text);
            return NULL;
        }
        Aggregate aggregate = {.kind = aggregate_names[a].kind};
        if (aggregate.kind == AGG_AT) { /* T: numbers and parameters only */
            Names constant = *row_names;
            constant.n_columns = 0;
            ExNode time = parse_part(m, text + j + 1, (size_t)commas[0] - (j + 1), &constant,
                                     metric, why, why_size);
            if (time == EX_NONE || !ex_is_const(m->pool, time, &aggregate.at_time)) {
                if (time != EX_NONE)
                    snprintf(why, why_size, "--metric %s: at(T, ...): T must be a number",
                             metric);
                free(out.text);
                return NULL;
            }
        }
        ExNode inner = parse_part(m, text + start, (size_t)close - start, row_names, metric, why,
                                  why_size);
        if (inner == EX_NONE) {
            free(out.text);
            return NULL;
        }
        if (m->n_aggregates == m->aggregate_capacity) {
            int capacity = m->aggregate_capacity ? 2 * m->aggregate_capacity : 8;
            Aggregate *aggregates = realloc(m->aggregates, (size_t)capacity * sizeof *aggregates);
            ExNode *inners = aggregates ? realloc(m->inner, (size_t)capacity * sizeof *inners) : NULL;
            if (aggregates) m->aggregates = aggregates;
            if (inners) m->inner = inners;
            if (!aggregates || !inners) {
                snprintf(why, why_size, "out of memory");
                free(out.text);
                return NULL;
            }
            m->aggregate_capacity = capacity;
        }
        m->aggregates[m->n_aggregates] = aggregate;
        m->inner[m->n_aggregates] = inner;
        char placeholder[32];
        snprintf(placeholder, sizeof placeholder, "__agg%d", m->n_aggregates++);
        out_add(&out, placeholder, strlen(placeholder));
        i = (size_t)close + 1;
    }
    if (out.failed) {
        snprintf(why, why_size, "out of memory");
        free(out.text);
        return NULL;
    }
    return out.text;
}

SweepMetrics *sweep_metrics_new(const char *const *texts, int n, const BgModel *model,
                                const char *const *param_names, int n_params, char *why,
                                size_t why_size)
{
    SweepMetrics *m = calloc(1, sizeof *m);
    if (!m || !(m->pool = ex_pool_new())) {
        free(m);
        snprintf(why, why_size, "out of memory");
        return NULL;
    }
    m->n_columns = bg_model_n_columns(model);
    m->n_params = n_params;
    m->names = calloc((size_t)n + 1, sizeof *m->names);
    m->outer = calloc((size_t)n + 1, sizeof *m->outer);
    char **outer_texts = calloc((size_t)n + 1, sizeof *outer_texts);
    int failed = !m->names || !m->outer || !outer_texts;
    if (failed) snprintf(why, why_size, "out of memory");
    Names row_names = {model, param_names, n_params, m->n_columns, m->n_columns, -1};
    for (int k = 0; k < n && !failed; k++) {
        const char *equals = strchr(texts[k], '=');
        if (!equals || equals == texts[k]) {
            snprintf(why, why_size, "--metric '%s': expected NAME=EXPR", texts[k]);
            failed = 1;
            break;
        }
        m->names[k] = strndup(texts[k], (size_t)(equals - texts[k]));
        m->n_metrics = k + 1;
        if (!m->names[k]) {
            snprintf(why, why_size, "out of memory");
            failed = 1;
            break;
        }
        outer_texts[k] = rewrite(m, m->names[k], equals + 1, &row_names, why, why_size);
        failed = !outer_texts[k];
    }
    /* the outer expressions, once every aggregate has its variable */
    Names outer_names = {model, param_names, n_params, 0, 0, 0};
    outer_names.n_before = m->n_aggregates;
    outer_names.offset = m->n_aggregates;
    for (int k = 0; k < n && !failed; k++) {
        ExError err = {0};
        m->outer[k] = ex_parse(m->pool, outer_texts[k], resolve, &outer_names, &err);
        if (m->outer[k] == EX_NONE) {
            snprintf(why, why_size, "--metric %s: %s (a column's name is read only inside "
                     "final(), max(), ... : %s)", m->names[k], err.message, texts[k]);
            failed = 1;
        }
    }
    for (int k = 0; k < n && outer_texts; k++) free(outer_texts[k]);
    free(outer_texts);
    if (!failed) {
        m->tape = ex_tape_new(m->pool, m->inner, m->n_aggregates);
        m->scratch = m->tape ? calloc((size_t)ex_tape_n_scratch(m->tape) + 1, sizeof(double)) : NULL;
        m->inner_values = calloc((size_t)m->n_aggregates + 1, sizeof(double));
        m->row_vars = calloc((size_t)m->n_columns + n_params + 1, sizeof(double));
        m->outer_vars = calloc((size_t)m->n_aggregates + n_params + 1, sizeof(double));
        failed = !m->tape || !m->scratch || !m->inner_values || !m->row_vars || !m->outer_vars;
        if (failed) snprintf(why, why_size, "out of memory");
    }
    if (failed) {
        sweep_metrics_free(m);
        return NULL;
    }
    return m;
}

void sweep_metrics_free(SweepMetrics *m)
{
    if (!m) return;
    for (int k = 0; m->names && k < m->n_metrics; k++) free(m->names[k]);
    free(m->names);
    free(m->outer);
    free(m->aggregates);
    free(m->inner);
    ex_tape_free(m->tape);
    free(m->scratch);
    free(m->inner_values);
    free(m->row_vars);
    free(m->outer_vars);
    ex_pool_free(m->pool);
    free(m);
}

int sweep_metrics_count(const SweepMetrics *m)
{
    return m->n_metrics;
}

const char *sweep_metrics_name(const SweepMetrics *m, int k)
{
    return m->names[k];
}

void sweep_metrics_start(SweepMetrics *m, const double *params)
{
    for (int p = 0; p < m->n_params; p++) {
        m->row_vars[m->n_columns + p] = params[p];
        m->outer_vars[m->n_aggregates + p] = params[p];
    }
    for (int a = 0; a < m->n_aggregates; a++) {
        Aggregate *g = &m->aggregates[a];
        g->rows = 0;
        g->value = g->kind == AGG_AT ? NAN : 0;
    }
}

void sweep_metrics_row(SweepMetrics *m, const double *row)
{
    memcpy(m->row_vars, row, (size_t)m->n_columns * sizeof(double));
    ex_tape_eval(m->tape, m->row_vars, m->scratch, m->inner_values);
    double t = row[0];
    for (int a = 0; a < m->n_aggregates; a++) {
        Aggregate *g = &m->aggregates[a];
        double v = m->inner_values[a];
        switch (g->kind) {
        case AGG_FINAL: g->value = v; break;
        case AGG_INITIAL:
            if (g->rows == 0) g->value = v;
            break;
        case AGG_MAX: /* a NaN row makes the metric NaN (it stays: NaN compares false) */
            if (g->rows == 0 || isnan(v) || v > g->value) g->value = v;
            break;
        case AGG_MIN:
            if (g->rows == 0 || isnan(v) || v < g->value) g->value = v;
            break;
        case AGG_MEAN:
        case AGG_INTEGRAL:
            if (g->rows > 0) g->value += 0.5 * (t - g->last_t) * (v + g->last_value);
            break;
        case AGG_AT:
            if (t == g->at_time) g->value = v;
            else if (g->rows > 0 && g->last_t < g->at_time && g->at_time < t)
                g->value = g->last_value + (v - g->last_value) * (g->at_time - g->last_t) /
                                               (t - g->last_t);
            break;
        }
        if (g->rows == 0) g->first_t = t;
        g->last_t = t;
        g->last_value = v;
        g->rows++;
    }
}

void sweep_metrics_finish(SweepMetrics *m, double *values)
{
    for (int a = 0; a < m->n_aggregates; a++) {
        const Aggregate *g = &m->aggregates[a];
        double v = g->value;
        if (g->rows == 0) v = NAN;
        else if (g->kind == AGG_MEAN)
            v = g->last_t > g->first_t ? g->value / (g->last_t - g->first_t) : g->last_value;
        m->outer_vars[a] = v;
    }
    for (int k = 0; k < m->n_metrics; k++) values[k] = ex_eval(m->pool, m->outer[k], m->outer_vars);
}
