/* Diagnostics are collected, not printed: each stage appends "file:line: severity: message"
 * entries and goes on where it can, so one run reports several problems. The status messages
 * come from the same X-macro list as the enum. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "internal.h"

typedef struct {
    BgDiag public_view;
    char *file;
    char *message;
} DiagEntry;

struct BgDiags {
    DiagEntry *entries;
    int count, capacity;
    int errors;
};

static const char *const status_messages[] = {
#define BG_STATUS_TEXT(code, text) text,
    BG_STATUS_LIST(BG_STATUS_TEXT)
#undef BG_STATUS_TEXT
};

const char *bg_status_message(BgStatus status)
{
    if ((int)status < 0 || status >= BG_STATUS_COUNT) return "unknown status";
    return status_messages[status];
}

BgDiags *bg_diags_new(void)
{
    return bg_calloc(1, sizeof(BgDiags));
}

void bg_diags_clear(BgDiags *diags)
{
    if (!diags) return;
    for (int i = 0; i < diags->count; i++) {
        bg_free(diags->entries[i].file);
        bg_free(diags->entries[i].message);
    }
    diags->count = 0;
    diags->errors = 0;
}

void bg_diags_free(BgDiags *diags)
{
    if (!diags) return;
    bg_diags_clear(diags);
    bg_free(diags->entries);
    bg_free(diags);
}

int bg_diags_count(const BgDiags *diags)
{
    return diags ? diags->count : 0;
}

int bg_diags_errors(const BgDiags *diags)
{
    return diags ? diags->errors : 0;
}

const BgDiag *bg_diags_get(const BgDiags *diags, int i)
{
    if (!diags || i < 0 || i >= diags->count) return NULL;
    return &diags->entries[i].public_view;
}

void bg_diag_vadd(BgDiags *diags, BgSeverity severity, BgStatus code, const char *file,
                  int line, const char *stage, const char *fmt, va_list args)
{
    if (!diags) return;
    if (bg_grow(&diags->entries, &diags->capacity, diags->count + 1, sizeof(DiagEntry)) < 0)
        return; /* out of memory: the caller's status code still says what failed */
    char text[1024];
    vsnprintf(text, sizeof text, fmt, args);
    DiagEntry *entry = &diags->entries[diags->count];
    entry->file = file ? bg_strdup(file) : NULL;
    entry->message = bg_strdup(text);
    if (!entry->message || (file && !entry->file)) {
        bg_free(entry->file);
        bg_free(entry->message);
        return;
    }
    entry->public_view = (BgDiag){severity, code, entry->file, line, stage, entry->message};
    diags->count++;
    if (severity == BG_ERROR) diags->errors++;
}

void bg_diag_add(BgDiags *diags, BgSeverity severity, BgStatus code, const char *file, int line,
                 const char *stage, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    bg_diag_vadd(diags, severity, code, file, line, stage, fmt, args);
    va_end(args);
}

static const char *severity_name(BgSeverity severity)
{
    switch (severity) {
    case BG_NOTE: return "note";
    case BG_WARNING: return "warning";
    default: return "error";
    }
}

int bg_diag_format(const BgDiag *diag, char *buf, size_t size)
{
    char place[512] = "";
    if (diag->file && diag->line > 0) snprintf(place, sizeof place, "%s:%d: ", diag->file, diag->line);
    else if (diag->file) snprintf(place, sizeof place, "%s: ", diag->file);
    if (diag->stage)
        return snprintf(buf, size, "%s%s: %s [%s]", place, severity_name(diag->severity),
                        diag->message, diag->stage);
    return snprintf(buf, size, "%s%s: %s", place, severity_name(diag->severity), diag->message);
}

int bg_error_at(BgDiags *diags, BgStatus code, const char *stage, BgLoc at, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    bg_diag_vadd(diags, BG_ERROR, code, at.file, at.line, stage, fmt, args);
    va_end(args);
    return -1;
}

BgTally bg_tally_start(const BgDiags *diags, const char *stage)
{
    return (BgTally){stage, bg_diags_count(diags), 0, BG_OK, BG_OK};
}

int bg_tally_errors(BgTally *tally, const BgDiags *diags)
{
    int count = bg_diags_count(diags);
    if (tally->read > count) tally->read = count; /* the caller cleared the list */
    for (; tally->read < count; tally->read++) {
        const BgDiag *diag = &diags->entries[tally->read].public_view;
        if (diag->severity != BG_ERROR || strcmp(diag->stage, tally->stage) != 0) continue;
        if (tally->errors++ == 0) tally->first = diag->code;
        tally->latest = diag->code;
    }
    return tally->errors;
}
