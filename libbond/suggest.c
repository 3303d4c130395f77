/* "Did you mean": the known names nearest to a misspelt one, by edit distance (insertions,
 * deletions, substitutions and swaps of neighbours, each costing 1). Only asked on an error,
 * so a plain O(length^2) per candidate is cheap enough even over every name of a big model. */
#include <stdio.h>
#include <string.h>

#include "internal.h"

#define NEAR_MAX_LENGTH 64 /* longer names are compared by nothing: a typo in them is rare */

/* The edit distance of a and b, or limit + 1 once it is sure to exceed limit. */
static int edit_distance(const char *a, const char *b, int limit)
{
    int la = (int)strlen(a), lb = (int)strlen(b);
    if (la > NEAR_MAX_LENGTH || lb > NEAR_MAX_LENGTH) return limit + 1;
    if (la - lb > limit || lb - la > limit) return limit + 1;
    int rows[3][NEAR_MAX_LENGTH + 1]; /* the rows i - 2, i - 1 and i of the table */
    for (int j = 0; j <= lb; j++) rows[1][j] = j;
    for (int i = 1; i <= la; i++) {
        int *row = rows[(i + 1) % 3], *above = rows[i % 3], *two_above = rows[(i + 2) % 3];
        row[0] = i;
        int row_min = i;
        for (int j = 1; j <= lb; j++) {
            int cost = a[i - 1] != b[j - 1];
            int best = above[j - 1] + cost;
            if (above[j] + 1 < best) best = above[j] + 1;
            if (row[j - 1] + 1 < best) best = row[j - 1] + 1;
            if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] &&
                two_above[j - 2] + 1 < best)
                best = two_above[j - 2] + 1;
            row[j] = best;
            if (best < row_min) row_min = best;
        }
        if (row_min > limit) return limit + 1;
    }
    return rows[(la + 1) % 3][lb];
}

void bg_nearest_init(BgNearest *nearest, const char *wanted)
{
    memset(nearest, 0, sizeof *nearest);
    nearest->wanted = wanted;
    /* one typo in a short name, two in a longer one; "x" is not a misspelt "k" */
    size_t length = strlen(wanted);
    nearest->limit = length <= 1 ? 0 : length <= 4 ? 1 : 2;
}

void bg_nearest_offer(BgNearest *nearest, const char *candidate)
{
    if (!candidate || strcmp(candidate, nearest->wanted) == 0) return;
    nearest->n_offered++;
    int distance = edit_distance(nearest->wanted, candidate, nearest->limit);
    if (distance > nearest->limit) return;
    for (int i = 0; i < nearest->n; i++)
        if (strcmp(nearest->names[i], candidate) == 0) return;
    /* keep the BG_NEAREST_MAX nearest, the first offered first among equals */
    int at = nearest->n;
    while (at > 0 && nearest->distances[at - 1] > distance) at--;
    if (at >= BG_NEAREST_MAX) return;
    int last = nearest->n < BG_NEAREST_MAX ? nearest->n : BG_NEAREST_MAX - 1;
    for (int i = last; i > at; i--) {
        nearest->names[i] = nearest->names[i - 1];
        nearest->distances[i] = nearest->distances[i - 1];
    }
    nearest->names[at] = candidate;
    nearest->distances[at] = distance;
    if (nearest->n < BG_NEAREST_MAX) nearest->n++;
}

const char *bg_nearest_text(const BgNearest *nearest, char *buf, size_t size)
{
    if (size == 0) return buf;
    buf[0] = '\0';
    if (nearest->n == 0) return buf;
    size_t used = (size_t)snprintf(buf, size, " (did you mean ");
    for (int i = 0; i < nearest->n && used < size; i++)
        used += (size_t)snprintf(buf + used, size - used, "%s'%s'",
                                 i == 0 ? "" : i + 1 == nearest->n ? " or " : ", ",
                                 nearest->names[i]);
    if (used < size) snprintf(buf + used, size - used, "?)");
    return buf;
}
