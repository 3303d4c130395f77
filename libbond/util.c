/* Two small containers of the graph: an arena for its per-object data, and a string -> int
 * map with open addressing (names of parameters, states, signals; ids of elements and bonds).
 * Loading stays linear in the size of the graph because every lookup is O(1) on average. */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "internal.h"

/* ---- Arena --------------------------------------------------------------------------------- */

typedef struct ArenaChunk {
    struct ArenaChunk *next;
    size_t used, size;
    max_align_t data[]; /* size bytes */
} ArenaChunk;

struct BgArena {
    ArenaChunk *head;
    size_t bytes;
};

enum { ARENA_FIRST_CHUNK = 4096, ARENA_MAX_CHUNK = 1 << 24 };

BgArena *bg_arena_new(void)
{
    return bg_calloc(1, sizeof(BgArena));
}

void bg_arena_free(BgArena *arena)
{
    if (!arena) return;
    for (ArenaChunk *chunk = arena->head, *next; chunk; chunk = next) {
        next = chunk->next;
        bg_free(chunk);
    }
    bg_free(arena);
}

void *bg_arena_alloc(BgArena *arena, size_t size)
{
    if (!arena) return NULL;
    size = (size + 7) & ~(size_t)7;
    if (size == 0) size = 8;
    ArenaChunk *chunk = arena->head;
    if (!chunk || chunk->size - chunk->used < size) {
        /* chunks double up to 16 MiB: few mallocs for a big graph, little waste for a small one */
        size_t chunk_size = chunk ? chunk->size * 2 : ARENA_FIRST_CHUNK;
        if (chunk_size > ARENA_MAX_CHUNK) chunk_size = ARENA_MAX_CHUNK;
        if (chunk_size < size) chunk_size = size;
        ArenaChunk *fresh = bg_malloc(sizeof *fresh + chunk_size);
        if (!fresh) return NULL;
        fresh->next = chunk;
        fresh->used = 0;
        fresh->size = chunk_size;
        arena->head = chunk = fresh;
        arena->bytes += sizeof *fresh + chunk_size;
    }
    void *at = (char *)chunk->data + chunk->used;
    chunk->used += size;
    return at;
}

char *bg_arena_strndup(BgArena *arena, const char *text, size_t length)
{
    char *copy = bg_arena_alloc(arena, length + 1);
    if (!copy) return NULL;
    memcpy(copy, text, length);
    copy[length] = '\0';
    return copy;
}

char *bg_arena_strdup(BgArena *arena, const char *text)
{
    return text ? bg_arena_strndup(arena, text, strlen(text)) : NULL;
}

size_t bg_arena_bytes(const BgArena *arena)
{
    return arena ? arena->bytes : 0;
}

/* ---- Name map ------------------------------------------------------------------------------ */

/* Two layouts. A plain map is a hash table of pointers to the names (16 bytes a slot), for
 * the small maps of a build (ports, instances, files). A sorted map, for the graph's big maps
 * (element ids, bond ids, variable names), keeps only a hash and a value (8 bytes an entry)
 * and asks key(ctx, value) for the name, which the objects themselves hold: while a file is
 * read it only appends, in order, and bg_names_freeze sorts it once by hash, so loading a
 * 10^6-stage model touches no table at random. Negative values (poisoned names) have no
 * object to ask: their names are kept in a side list. */
typedef struct {
    const char *name; /* NULL marks an empty slot; not owned */
    int value;
    uint32_t hash;
} NameSlot;

typedef struct {
    uint32_t hash;
    int32_t value; /* <= SIDE: a negative value, its name at side[SIDE - value] */
} Entry;

enum { NO_ENTRY = -1, SIDE = -3 };

struct BgNameMap {
    /* plain */
    NameSlot *slots;
    size_t capacity; /* power of two */
    /* sorted */
    Entry *entries;
    size_t cap_entries;
    int frozen; /* entries in hash order, names unique */
    BgNameKeyFn key;
    const void *key_ctx;
    const char **side;
    int *side_value;
    int n_side, cap_side;

    size_t count;
};

static uint32_t hash_name(const char *name)
{
    uint32_t hash = 2166136261u; /* FNV-1a */
    for (const unsigned char *p = (const unsigned char *)name; *p; p++) {
        hash ^= *p;
        hash *= 16777619u;
    }
    return hash;
}

BgNameMap *bg_names_new(void)
{
    BgNameMap *map = bg_calloc(1, sizeof *map);
    if (!map) return NULL;
    map->capacity = 16;
    map->slots = bg_calloc(map->capacity, sizeof *map->slots);
    if (!map->slots) {
        bg_free(map);
        return NULL;
    }
    return map;
}

BgNameMap *bg_names_new_sorted(BgNameKeyFn key, const void *ctx)
{
    BgNameMap *map = bg_calloc(1, sizeof *map);
    if (!map) return NULL;
    map->key = key;
    map->key_ctx = ctx;
    map->frozen = 1; /* empty */
    return map;
}

void bg_names_free(BgNameMap *map)
{
    if (!map) return;
    bg_free(map->slots);
    bg_free(map->entries);
    bg_free(map->side);
    bg_free(map->side_value);
    bg_free(map);
}

/* ---- plain ---- */

static NameSlot *find_slot(NameSlot *slots, size_t capacity, const char *name, uint32_t hash)
{
    size_t mask = capacity - 1;
    for (size_t i = hash & mask;; i = (i + 1) & mask) {
        NameSlot *slot = &slots[i];
        if (!slot->name || (slot->hash == hash && strcmp(slot->name, name) == 0)) return slot;
    }
}

static int grow(BgNameMap *map)
{
    size_t capacity = map->capacity * 2;
    NameSlot *slots = bg_calloc(capacity, sizeof *slots);
    if (!slots) return -1;
    for (size_t i = 0; i < map->capacity; i++) {
        NameSlot *old = &map->slots[i];
        if (old->name) *find_slot(slots, capacity, old->name, old->hash) = *old;
    }
    bg_free(map->slots);
    map->slots = slots;
    map->capacity = capacity;
    return 0;
}

static int plain_put(BgNameMap *map, const char *name, int value)
{
    if ((map->count + 1) * 4 > map->capacity * 3 && grow(map) < 0) return -1;
    uint32_t hash = hash_name(name);
    NameSlot *slot = find_slot(map->slots, map->capacity, name, hash);
    if (slot->name) return 1;
    *slot = (NameSlot){name, value, hash};
    map->count++;
    return 0;
}

/* ---- sorted ---- */

static const char *entry_name(const BgNameMap *map, int32_t stored)
{
    return stored <= SIDE ? map->side[SIDE - stored] : map->key(map->key_ctx, stored);
}

static int entry_value(const BgNameMap *map, int32_t stored)
{
    return stored <= SIDE ? map->side_value[SIDE - stored] : stored;
}

/* The entry with this hash and name: by binary search once frozen; before that (rare: the
 * builder does not ask) by looking at every entry. */
static int sorted_get(const BgNameMap *map, const char *name, uint32_t hash)
{
    size_t lo = 0, n = map->count;
    if (map->frozen) {
        size_t hi = n;
        while (lo < hi) {
            size_t mid = lo + (hi - lo) / 2;
            if (map->entries[mid].hash < hash) lo = mid + 1;
            else hi = mid;
        }
    }
    for (size_t i = lo; i < n && (!map->frozen || map->entries[i].hash == hash); i++)
        if (map->entries[i].hash == hash && strcmp(entry_name(map, map->entries[i].value), name) == 0)
            return entry_value(map, map->entries[i].value);
    return -1;
}

static int sorted_put(BgNameMap *map, const char *name, int value)
{
    if (map->count == map->cap_entries) {
        size_t cap = map->cap_entries ? map->cap_entries * 2 : 64;
        Entry *grown = bg_realloc(map->entries, cap * sizeof *grown);
        if (!grown) return -1;
        map->entries = grown;
        map->cap_entries = cap;
    }
    int32_t stored = value;
    if (value < 0) { /* no object to name it: keep the name aside */
        if (bg_grow(&map->side, &map->cap_side, map->n_side + 1, sizeof *map->side) < 0) return -1;
        int *values = bg_realloc(map->side_value, (size_t)map->cap_side * sizeof *values);
        if (!values) return -1;
        map->side_value = values;
        map->side[map->n_side] = name;
        map->side_value[map->n_side] = value;
        stored = SIDE - map->n_side++;
    }
    map->entries[map->count++] = (Entry){hash_name(name), stored};
    map->frozen = 0;
    return 0;
}

int bg_names_freeze(BgNameMap *map, void (*duplicate)(void *user, int first, int again),
                    void *user)
{
    if (map->slots || map->frozen) return 0;
    size_t n = map->count;
    Entry *other = bg_malloc((n + 1) * sizeof *other);
    if (!other) return -1;
    /* least significant digit first, 8 bits a pass, stable: equal hashes keep the order
     * they were added in, so the first of a duplicate pair is the one added first; four
     * sequential passes, and counts small enough for the stack */
    size_t count[257];
    Entry *from = map->entries, *to = other;
    for (int shift = 0; shift < 32; shift += 8) {
        memset(count, 0, sizeof count);
        for (size_t i = 0; i < n; i++) count[((from[i].hash >> shift) & 0xff) + 1]++;
        for (size_t d = 1; d <= 256; d++) count[d] += count[d - 1];
        for (size_t i = 0; i < n; i++) to[count[(from[i].hash >> shift) & 0xff]++] = from[i];
        Entry *swap = from;
        from = to;
        to = swap;
    }
    /* an even number of passes: the sorted entries are back in map->entries */
    bg_free(other);
    /* runs of equal hashes: drop every entry whose name came earlier in its run */
    size_t kept = 0;
    for (size_t i = 0; i < n;) {
        size_t end = i;
        while (end < n && from[end].hash == from[i].hash) end++;
        if (end == i + 1) { /* the usual run of one: no name to look at */
            from[kept++] = from[i++];
            continue;
        }
        size_t run_start = kept;
        for (size_t k = i; k < end; k++) {
            const char *name = entry_name(map, from[k].value);
            size_t same = run_start;
            while (same < kept && strcmp(entry_name(map, from[same].value), name) != 0) same++;
            if (same < kept) {
                if (duplicate)
                    duplicate(user, entry_value(map, from[same].value), entry_value(map, from[k].value));
                continue;
            }
            from[kept++] = from[k];
        }
        i = end;
    }
    map->count = kept;
    map->frozen = 1;
    return 0;
}

int bg_names_reserve(BgNameMap *map, int count)
{
    if (map->slots || count <= 0 || (size_t)count <= map->cap_entries) return 0;
    Entry *grown = bg_realloc(map->entries, (size_t)count * sizeof *grown);
    if (!grown) return -1;
    map->entries = grown;
    map->cap_entries = (size_t)count;
    return 0;
}

/* ---- both ---- */

int bg_names_get(const BgNameMap *map, const char *name)
{
    if (!map || !name) return -1;
    uint32_t hash = hash_name(name);
    if (!map->slots) return sorted_get(map, name, hash);
    NameSlot *slot = find_slot(map->slots, map->capacity, name, hash);
    return slot->name ? slot->value : -1;
}

int bg_names_put(BgNameMap *map, const char *name, int value)
{
    return map->slots ? plain_put(map, name, value) : sorted_put(map, name, value);
}

BgValueText bg_value_text(double value)
{
    BgValueText out;
    if (isnan(value))
        snprintf(out.text, sizeof out.text, "NaN");
    else
        snprintf(out.text, sizeof out.text, "%g", value);
    return out;
}
