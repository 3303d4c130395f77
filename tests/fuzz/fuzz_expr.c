/* libFuzzer target for the expression parser: parse, print, re-parse (the round trip must give
 * the same node), differentiate and evaluate. Names a..z resolve to variables 0..25. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "../../libbond/expr.h"
#include "../../libbond/internal.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static int resolve(void *user, const char *name, ExRefKind kind)
{
    (void)user;
    if (kind != EX_REF_NAME || strlen(name) != 1 || name[0] < 'a' || name[0] > 'z') return -1;
    return name[0] - 'a';
}

static const char *var_name(void *user, int var)
{
    static const char names[] = "a\0b\0c\0d\0e\0f\0g\0h\0i\0j\0k\0l\0m\0n\0o\0p\0q\0r\0s\0t\0u\0v\0w\0x\0y\0z";
    (void)user;
    return &names[2 * var];
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > 4096) return 0;
    char text[4097];
    memcpy(text, data, size);
    text[size] = '\0';
    ExPool *pool = ex_pool_new();
    if (!pool) return 0;
    ExError err;
    ExNode node = ex_parse(pool, text, resolve, NULL, &err);
    if (node != EX_NONE) {
        char *printed = ex_print(pool, node, var_name, NULL);
        if (printed) {
            ExNode again = ex_parse(pool, printed, resolve, NULL, &err);
            if (again != node) __builtin_trap(); /* the round trip is a promise of ex_print */
        }
        bg_free(printed);
        char *latex = ex_print_latex(pool, node, var_name, NULL);
        bg_free(latex);
        double vars[26];
        for (int i = 0; i < 26; i++) vars[i] = 0.5 + 0.1 * i;
        (void)ex_eval(pool, ex_diff(pool, node, 0), vars);
    }
    ex_pool_free(pool);
    return 0;
}
