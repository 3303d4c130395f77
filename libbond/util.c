/* A string -> int map with open addressing (names of parameters, states, signals; ids of
 * elements and bonds). Loading stays linear in the size of the graph because every lookup is
 * O(1) on average. */
#include <string.h>

#include "internal.h"

typedef struct {
    char *name; /* NULL marks an empty slot */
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
    for (size_t i = 0; i < map->capacity; i++) bg_free(map->slots[i].name);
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
    char *copy = bg_strdup(name);
    if (!copy) return -1;
    slot->name = copy;
    slot->value = value;
    slot->hash = hash;
    map->count++;
    return 0;
}
