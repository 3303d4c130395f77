/* Two small containers of the graph: an arena for its per-object data, and a string -> int
 * map with open addressing (names of parameters, states, signals; ids of elements and bonds).
 * Loading stays linear in the size of the graph because every lookup is O(1) on average. */
#include <stddef.h>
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

typedef struct {
    const char *name; /* NULL marks an empty slot; not owned */
    int value;
    uint32_t hash;
} NameSlot;

struct BgNameMap {
    NameSlot *slots;
    size_t capacity; /* power of two */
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

void bg_names_free(BgNameMap *map)
{
    if (!map) return;
    bg_free(map->slots);
    bg_free(map);
}

static NameSlot *find_slot(NameSlot *slots, size_t capacity, const char *name, uint32_t hash)
{
    size_t mask = capacity - 1;
    for (size_t i = hash & mask;; i = (i + 1) & mask) {
        NameSlot *slot = &slots[i];
        if (!slot->name || (slot->hash == hash && strcmp(slot->name, name) == 0)) return slot;
    }
}

int bg_names_get(const BgNameMap *map, const char *name)
{
    if (!map || !name) return -1;
    NameSlot *slot = find_slot(map->slots, map->capacity, name, hash_name(name));
    return slot->name ? slot->value : -1;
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

int bg_names_put(BgNameMap *map, const char *name, int value)
{
    if ((map->count + 1) * 4 > map->capacity * 3 && grow(map) < 0) return -1;
    uint32_t hash = hash_name(name);
    NameSlot *slot = find_slot(map->slots, map->capacity, name, hash);
    if (slot->name) return 1;
    slot->name = name;
    slot->value = value;
    slot->hash = hash;
    map->count++;
    return 0;
}

int bg_names_set(BgNameMap *map, const char *name, int value)
{
    if (!map || !name) return -1;
    NameSlot *slot = find_slot(map->slots, map->capacity, name, hash_name(name));
    if (!slot->name) return -1;
    slot->value = value;
    return 0;
}
