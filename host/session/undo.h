/* undo.h - bounded undo/redo history of state snapshots (opaque byte blobs).
 *
 * The session packs its small user state (correspondences, lines, picks,
 * template parameters, association mode) into a blob before every
 * operation; undo hands back the previous blob and keeps the current one
 * for redo. Snapshots rather than commands: the state is small (kilobytes)
 * and one restore path serves every operation. Not thread-safe.
 */
#ifndef HOST_UNDO_H
#define HOST_UNDO_H

#include <stddef.h>
#include <stdint.h>

#define UNDO_LABEL_MAX 48
#define UNDO_DEFAULT_STEPS 256
#define UNDO_DEFAULT_BYTES (64u * 1024 * 1024)

struct undo;

/* A history keeping at most max_steps undo steps and max_bytes of blobs
 * (the oldest are dropped first). NULL + errno on failure. */
struct undo *undo_new(uint32_t max_steps, size_t max_bytes);
void undo_free(struct undo *u);		/* accepts NULL */

/* Records the state before an operation named label (copied); clears the
 * redo list. Returns 0, -ENOMEM, -E2BIG (one blob bigger than max_bytes). */
int undo_push(struct undo *u, const char *label, const void *blob, size_t len);

/* Steps back: stores cur (the present state) for redo and returns the
 * previous state in *blob (malloc'ed, caller frees) and its label in
 * *label (valid until the next call). -ENOENT when there is nothing. */
int undo_undo(struct undo *u, const void *cur, size_t curlen, void **blob,
	      size_t *len, const char **label);
/* The opposite of undo_undo. -ENOENT when there is nothing to redo. */
int undo_redo(struct undo *u, const void *cur, size_t curlen, void **blob,
	      size_t *len, const char **label);

uint32_t undo_count(const struct undo *u);	/* undo steps available */
uint32_t undo_redo_count(const struct undo *u);
/* Label of the step undo would revert / redo would repeat, or NULL. */
const char *undo_peek(const struct undo *u);
const char *undo_peek_redo(const struct undo *u);
void undo_clear(struct undo *u);

#endif
