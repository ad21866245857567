/* library_rows.c - the result sets the scan library's SQL backends return. */
#include <errno.h>
#include <stdlib.h>

#include "host/library/library_db.h"

int lib_rows_init(struct lib_rows *r, int nrows, int ncols)
{
	r->nrows = nrows;
	r->ncols = ncols;
	r->cell = calloc((size_t)(nrows ? nrows : 1) * (size_t)(ncols ? ncols : 1), sizeof(char *));
	return r->cell ? 0 : -ENOMEM;
}

void lib_rows_free(struct lib_rows *r)
{
	if (!r || !r->cell)
		return;
	for (int i = 0; i < r->nrows * r->ncols; i++)
		free(r->cell[i]);
	free(r->cell);
	r->cell = NULL;
	r->nrows = 0;
}
