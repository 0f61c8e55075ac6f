/* The layout of a C struct as the compiler lays it out, for the ctypes mirrors of
 * scarab/compiled.py to be checked against when a library loads (a field added on one side
 * only would otherwise shift every later one and corrupt memory silently).
 *
 * STRUCT_LAYOUT(function, Type, entries...) defines
 *     int64_t function(const char **names, int64_t *offsets_sizes, int64_t capacity, int64_t *count)
 * which writes up to `capacity` field names, offsets and sizes (offsets and sizes
 * interleaved) of the entries (LAYOUT_FIELD(Type, name) for every field of Type, in order),
 * returns sizeof(Type), and the field count in *count. */
#ifndef SCARAB_LAYOUT_H
#define SCARAB_LAYOUT_H
#include <stddef.h>
#include <stdint.h>

#define STRUCT_LAYOUT(function, Type, ...)                                                         \
    int64_t function(const char **names, int64_t *offsets_sizes, int64_t capacity, int64_t *count) \
    {                                                                                              \
        static const struct { const char *name; size_t offset, size; } fields[] = {               \
            __VA_ARGS__};                                                                          \
        const int64_t total = (int64_t)(sizeof(fields) / sizeof(fields[0]));                       \
        for (int64_t f = 0; f < total && f < capacity; f++) {                                      \
            names[f] = fields[f].name;                                                             \
            offsets_sizes[2 * f] = (int64_t)fields[f].offset;                                      \
            offsets_sizes[2 * f + 1] = (int64_t)fields[f].size;                                    \
        }                                                                                          \
        *count = total;                                                                            \
        return (int64_t)sizeof(Type);                                                              \
    }
#define LAYOUT_FIELD(Type, name) {#name, offsetof(Type, name), sizeof(((Type *)0)->name)},
#endif
