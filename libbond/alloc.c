/* Allocation through one hook (Lua's lua_Alloc), so a test can make the Nth allocation fail
 * and prove that every failure path frees what it took; plus the small string helpers that
 * sit on top of it. */
#define _DEFAULT_SOURCE /* madvise, MADV_HUGEPAGE */
#include <stdarg.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

#if defined(__linux__)
#include <sys/mman.h>
#endif
#if defined(__GLIBC__)
#include <malloc.h> /* malloc_usable_size */
#endif

/* Blocks this large are the arrays of a big model (10^6 stages: elements, bonds, name maps,
 * tapes, vectors). On Linux the default allocator asks for transparent huge pages for them:
 * the kernel then faults in 2 MiB at a time instead of 4 KiB, which on a virtual machine
 * halves the time it takes to load such a model. A hint only: nothing depends on it. */
#define HUGE_BLOCK ((size_t)4 << 20)
#define HUGE_PAGE  ((size_t)2 << 20)

static void advise_huge(void *ptr, size_t size)
{
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    if (!ptr || size < HUGE_BLOCK) return;
    uintptr_t start = ((uintptr_t)ptr + HUGE_PAGE - 1) & ~(uintptr_t)(HUGE_PAGE - 1);
    uintptr_t end = ((uintptr_t)ptr + size) & ~(uintptr_t)(HUGE_PAGE - 1);
    if (end > start) madvise((void *)start, end - start, MADV_HUGEPAGE);
#else
    (void)ptr, (void)size;
#endif
}

static void *default_alloc(void *user, void *ptr, size_t new_size)
{
    (void)user;
    if (new_size == 0) {
        free(ptr);
        return NULL;
    }
#if defined(__GLIBC__) && defined(__linux__)
    /* A big block that grows is copied into a fresh one rather than grown in place: the
     * advice splits the kernel's mapping, after which glibc cannot mremap it and would copy
     * anyway, and a copy costs less than the 4 KiB faults it saves. */
    if (ptr && new_size >= HUGE_BLOCK) {
        size_t old_size = malloc_usable_size(ptr);
        if (old_size >= new_size) return ptr;
        void *fresh = malloc(new_size);
        if (!fresh) return NULL;
        advise_huge(fresh, new_size);
        memcpy(fresh, ptr, old_size);
        free(ptr);
        return fresh;
    }
#endif
    void *block = realloc(ptr, new_size);
    if (!ptr) advise_huge(block, new_size);
    return block;
}

static BgAllocFn alloc_fn = default_alloc;
static void *alloc_user;

void bg_set_allocator(BgAllocFn fn, void *user)
{
    alloc_fn = fn ? fn : default_alloc;
    alloc_user = fn ? user : NULL;
}

void *bg_malloc(size_t size)
{
    return alloc_fn(alloc_user, NULL, size ? size : 1);
}

void *bg_calloc(size_t count, size_t size)
{
    if (size && count > SIZE_MAX / size) return NULL;
    size_t total = count * size;
    if (alloc_fn == default_alloc) {
        /* calloc knows when its pages are fresh from the kernel, hence already zero: a big
         * array then costs a page only where it is written, not a pass over all of it. */
        void *block = calloc(1, total ? total : 1);
        advise_huge(block, total);
        return block;
    }
    void *ptr = bg_malloc(total);
    if (ptr) memset(ptr, 0, total ? total : 1);
    return ptr;
}

void *bg_realloc(void *ptr, size_t size)
{
    return alloc_fn(alloc_user, ptr, size ? size : 1);
}

void bg_free(void *ptr)
{
    if (ptr) alloc_fn(alloc_user, ptr, 0);
}

int bg_grow(void *array_ptr, int *capacity, int need, size_t elem_size)
{
    void **array = (void **)array_ptr;
    if (need <= *capacity) return 0;
    if (need < 0 || (size_t)need > SIZE_MAX / 2 / elem_size) return -1;
    int new_capacity = *capacity ? *capacity : 8;
    while (new_capacity < need) new_capacity = new_capacity > INT32_MAX / 2 ? need : new_capacity * 2;
    void *grown = bg_realloc(*array, (size_t)new_capacity * elem_size);
    if (!grown) return -1;
    *array = grown;
    *capacity = new_capacity;
    return 0;
}

char *bg_strdup(const char *text)
{
    if (!text) return NULL;
    size_t length = strlen(text);
    char *copy = bg_malloc(length + 1);
    if (copy) memcpy(copy, text, length + 1);
    return copy;
}

static char *vstrprintf(const char *fmt, va_list args)
{
    va_list copy;
    va_copy(copy, args);
    int length = vsnprintf(NULL, 0, fmt, copy);
    va_end(copy);
    if (length < 0) return NULL;
    char *text = bg_malloc((size_t)length + 1);
    if (text) vsnprintf(text, (size_t)length + 1, fmt, args);
    return text;
}

char *bg_strprintf(const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    char *text = vstrprintf(fmt, args);
    va_end(args);
    return text;
}

static int buf_reserve(BgBuf *buf, size_t extra)
{
    if (buf->failed) return -1;
    if (buf->length + extra + 1 <= buf->capacity) return 0;
    size_t capacity = buf->capacity ? buf->capacity : 64;
    while (capacity < buf->length + extra + 1) capacity *= 2;
    char *grown = bg_realloc(buf->text, capacity);
    if (!grown) {
        buf->failed = 1;
        return -1;
    }
    buf->text = grown;
    buf->capacity = capacity;
    return 0;
}

void bg_buf_append_n(BgBuf *buf, const char *text, size_t length)
{
    if (buf_reserve(buf, length) < 0) return;
    memcpy(buf->text + buf->length, text, length);
    buf->length += length;
    buf->text[buf->length] = '\0';
}

void bg_buf_append(BgBuf *buf, const char *text)
{
    bg_buf_append_n(buf, text, strlen(text));
}

void bg_buf_printf(BgBuf *buf, const char *fmt, ...)
{
    va_list args, copy;
    va_start(args, fmt);
    va_copy(copy, args);
    int length = vsnprintf(NULL, 0, fmt, copy);
    va_end(copy);
    if (length >= 0 && buf_reserve(buf, (size_t)length) == 0) {
        vsnprintf(buf->text + buf->length, (size_t)length + 1, fmt, args);
        buf->length += (size_t)length;
    }
    va_end(args);
}

char *bg_buf_take(BgBuf *buf)
{
    char *text = NULL;
    if (!buf->failed) {
        if (!buf->text) buf_reserve(buf, 0);
        if (!buf->failed) {
            text = buf->text;
            text[buf->length] = '\0';
            buf->text = NULL;
        }
    }
    bg_free(buf->text);
    memset(buf, 0, sizeof *buf);
    return text;
}
