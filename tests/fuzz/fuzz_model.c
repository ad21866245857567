/* fuzz_model.c - libFuzzer target: third-party model import through the isolated path.
 *
 * Every input goes through the parent-side checks that stand between a file
 * and the sandboxed assimp child: the PLY structure walk (ply_check) and the
 * strict decoder of what the child sends back (mesh_ipc_decode). Inputs that
 * the PLY walk accepts are also imported end to end (mesh_assimp_load: fork,
 * limits, seccomp, assimp, pipe, decode; one input in 8) as .ply or .glb by their magic
 * (anything else as .stl or .fbx by the size), so a decoder crash must come back as a message, never a signal here.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "host/mesh/mesh_io.h"
#include "host/mesh/mesh_ipc.h"
#include "host/mesh/ply_header.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static unsigned fuzz_hash(const uint8_t *d, size_t n)
{
	unsigned h = 2166136261u;

	for (size_t i = 0; i < n; i++)
		h = (h ^ d[i]) * 16777619u;
	return h;
}

static void check_failure(const struct mesh *m, const struct errbuf *eb)
{
	if (m->pos || m->tris || !memchr(eb->msg, 0, sizeof(eb->msg)) || !eb->msg[0])
		__builtin_trap();	/* failures leave nothing behind and say why */
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	static const char *const exts[] = { "stl", "fbx" };
	struct errbuf eb = { "" };
	struct mesh m;
	char path[64];
	FILE *f;
	int ply_ok;

	/* the IPC decoder: anything a compromised child could send */
	if (mesh_ipc_decode(data, size, "fuzz", &m, &eb) == 0) {
		uint8_t *enc;
		size_t len;

		if (mesh_validate(&m, NULL) || mesh_ipc_encode(&m, &enc, &len))
			__builtin_trap();
		if (len != size || memcmp(enc, data, size))
			__builtin_trap();	/* what it accepts round-trips exactly */
		free(enc);
		mesh_free(&m);
	} else {
		check_failure(&m, &eb);
	}

	/* the PLY walk, then the whole isolated import */
	ply_ok = ply_check((const char *)data, size, "fuzz.ply", &eb) == 0;
	/* a fork per input is slow under ASan: import end to end one input in 8
	 * (by content), so the in-process checks above keep their throughput */
	if (size < 4 || (!ply_ok && !memcmp(data, "ply", 3)) || fuzz_hash(data, size) % 8)
		return 0;
	snprintf(path, sizeof(path), "/tmp/fuzz_model_%d.%s", (int)getpid(),
		 !memcmp(data, "ply", 3) ? "ply" : !memcmp(data, "glTF", 4) ? "glb" : exts[size % 2]);
	if (!(f = fopen(path, "wb")))
		return 0;
	fwrite(data, 1, size, f);
	fclose(f);
	if (mesh_load(path, &m, &eb) == 0) {
		if (mesh_validate(&m, NULL))
			__builtin_trap();
		mesh_free(&m);
	} else {
		check_failure(&m, &eb);
		if (!strstr(eb.msg, path))
			__builtin_trap();	/* the message names the file */
	}
	unlink(path);
	return 0;
}
