/* mesh_assimp.c - importing any format assimp reads (PLY, glTF, FBX, ...) through its C API,
 * in a sandboxed child process (common/sandbox.h) that sends back only a mesh the parent
 * validates (host/mesh/mesh_ipc.h). */
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "common/sandbox.h"
#include "host/mesh/mesh_io.h"
#include "host/mesh/mesh_ipc.h"
#include "host/mesh/mesh_weld.h"
#include "host/mesh/ply_header.h"

static void count_scene(const struct aiScene *s, const struct aiNode *n, size_t *nv, size_t *nt)
{
	for (unsigned i = 0; i < n->mNumMeshes; i++) {
		const struct aiMesh *am = s->mMeshes[n->mMeshes[i]];

		*nv += am->mNumVertices;
		for (unsigned f = 0; f < am->mNumFaces; f++)
			*nt += am->mFaces[f].mNumIndices == 3;
	}
	for (unsigned c = 0; c < n->mNumChildren; c++)
		count_scene(s, n->mChildren[c], nv, nt);
}

struct collect {
	struct mesh *m;
	struct mesh_weld w;
	uint32_t nv, nt;
	int has_uv;
	unsigned mesh_no;	/* meshes visited, for messages */
	struct errbuf *eb;
	int rc;			/* first error: a face with a missing vertex */
};

static void collect_node(struct collect *c, const struct aiScene *s, const struct aiNode *n,
			 struct aiMatrix4x4 parent)
{
	struct aiMatrix4x4 t = parent;

	aiMultiplyMatrix4(&t, &n->mTransformation);
	for (unsigned i = 0; i < n->mNumMeshes; i++) {
		const struct aiMesh *am = s->mMeshes[n->mMeshes[i]];
		uint32_t *map = malloc(((size_t)am->mNumVertices + 1) * sizeof(uint32_t));

		c->mesh_no++;
		if (!map || c->rc)
			goto next;	/* caught by the count check */
		for (unsigned v = 0; v < am->mNumVertices; v++) {
			struct aiVector3D q = am->mVertices[v];
			float p[3];

			aiTransformVecByMatrix4(&q, &t);
			p[0] = q.x;
			p[1] = q.y;
			p[2] = q.z;
			map[v] = mesh_weld_vertex(&c->w, c->m->pos, &c->nv, p);
		}
		for (unsigned f = 0; f < am->mNumFaces; f++) {
			const struct aiFace *af = &am->mFaces[f];
			uint32_t *tri;
			int bad = 0;

			if (af->mNumIndices != 3)
				continue;	/* points and lines */
			for (int k = 0; k < 3; k++)
				bad |= af->mIndices[k] >= am->mNumVertices;
			if (bad) {
				unsigned v = af->mIndices[0] >= am->mNumVertices ? af->mIndices[0] :
					     af->mIndices[1] >= am->mNumVertices ? af->mIndices[1] :
					     af->mIndices[2];

				c->rc = errbuf_set(c->eb, -EINVAL, "face %u%s%.0u references vertex %u, "
						   "but %s has only %u vertices", f,
						   s->mNumMeshes > 1 ? " of mesh " : "",
						   s->mNumMeshes > 1 ? c->mesh_no : 0, v,
						   s->mNumMeshes > 1 ? "that mesh" : "the file",
						   am->mNumVertices);
				break;
			}
			tri = c->m->tris + 3 * c->nt;
			for (int k = 0; k < 3; k++) {
				unsigned src = af->mIndices[k];

				tri[k] = map[src];
				if (am->mTextureCoords[0]) {
					c->m->corner_uv[6 * c->nt + 2 * k] = am->mTextureCoords[0][src].x;
					c->m->corner_uv[6 * c->nt + 2 * k + 1] = am->mTextureCoords[0][src].y;
					c->has_uv = 1;
				}
			}
			if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2])
				continue;	/* welding made it degenerate */
			c->nt++;
		}
next:
		free(map);
	}
	for (unsigned k = 0; k < n->mNumChildren; k++)
		collect_node(c, s, n->mChildren[k], t);
}

/* The importer proper (runs in the child): assimp's scene to our mesh. buf/len
 * hold the file (hint: its extension) or are NULL to import by path. */
static int assimp_import(const char *path, const char *buf, size_t len, const char *hint,
			 struct mesh *m, struct errbuf *eb)
{
	const unsigned flags = aiProcess_Triangulate | aiProcess_SortByPType;
	const struct aiScene *s;
	struct collect c = { 0 };
	struct aiMatrix4x4 id;
	size_t nv = 0, nt = 0;
	int rc;

	memset(m, 0, sizeof(*m));
	s = buf ? aiImportFileFromMemory(buf, (unsigned)len, flags, hint) : aiImportFile(path, flags);
	if (!s) {
		const char *why = aiGetErrorString();

		return errbuf_set(eb, strstr(why, "bad_alloc") ? -ENOMEM : -EINVAL, "%s", why);
	}
	if (!s->mRootNode || !s->mNumMeshes) {
		aiReleaseImport(s);
		return errbuf_set(eb, -EINVAL, "the file has no mesh");
	}
	count_scene(s, s->mRootNode, &nv, &nt);
	if (!nv || !nt || nv > MESH_MAX_VERTS || nt > MESH_MAX_TRIS) {
		aiReleaseImport(s);
		return errbuf_set(eb, -EINVAL, "%zu vertices and %zu triangles: %s", nv, nt,
				  !nv || !nt ? "no triangle mesh" : "too many");
	}
	if ((rc = mesh_alloc(m, (uint32_t)nv, (uint32_t)nt)))
		goto out;
	m->corner_uv = calloc(nt * 6, sizeof(float));
	if (!m->corner_uv || mesh_weld_init(&c.w, nv)) {
		rc = -ENOMEM;
		goto out;
	}
	c.m = m;
	c.eb = eb;
	aiIdentityMatrix4(&id);
	collect_node(&c, s, s->mRootNode, id);
	if ((rc = c.rc))
		goto out;
	m->nverts = c.nv;
	m->ntris = c.nt;
	if (!c.has_uv) {
		free(m->corner_uv);
		m->corner_uv = NULL;
	} else if ((m->uv = calloc((size_t)m->nverts * 2 + 1, sizeof(float)))) {
		for (uint32_t t = m->ntris; t-- > 0;)
			for (int k = 0; k < 3; k++)
				memcpy(m->uv + 2 * m->tris[3 * t + k], m->corner_uv + 6 * t + 2 * k,
				       2 * sizeof(float));
	} else {
		rc = -ENOMEM;
		goto out;
	}
	if (!m->ntris) {
		rc = errbuf_set(eb, -EINVAL, "no non-degenerate triangles");
		goto out;
	}
	rc = mesh_validate(m, eb);
out:
	mesh_weld_free(&c.w);
	aiReleaseImport(s);
	if (rc)
		mesh_free(m);
	return rc;
}

struct import_job {
	const char *path;
	const char *hint;	/* extension, lower case */
	size_t size;		/* of the input file */
	int by_path;		/* formats with external files (glTF): assimp opens them */
};

/* assimp's warnings that mean it changed the data rather than refused it
 * ("Some faces had out-of-range indices. Those faces were dropped."): the
 * first one is kept and turns the import into a refusal. */
static char import_dropped[200];

static void import_log(const char *msg, char *user)
{
	(void)user;
	if (!import_dropped[0] && (strstr(msg, "out-of-range") || strstr(msg, "out of range")) &&
	    strncmp(msg, "Info", 4) && strncmp(msg, "Debug", 5)) {
		const char *t = strstr(msg, ": ");

		snprintf(import_dropped, sizeof(import_dropped), "%s", t ? t + 2 : msg);
		import_dropped[strcspn(import_dropped, "\n")] = 0;
	}
}

/* Child side: read the input fd, import, send the mesh or the refusal. */
static int import_child(void *arg, int in_fd, int out_fd)
{
	const struct import_job *j = arg;
	struct errbuf eb = { "" };
	struct mesh m;
	uint8_t *msg = NULL;
	char *buf = NULL;
	size_t len = 0, got = 0;
	int rc;

	if (!j->by_path) {
		if (!(buf = malloc(j->size + 1)))
			return -ENOMEM;
		while (got < j->size) {
			ssize_t n = read(in_fd, buf + got, j->size - got);

			if (n <= 0)
				return 1;
			got += (size_t)n;
		}
	}
	{
		struct aiLogStream ls = { import_log, NULL };

		aiAttachLogStream(&ls);
	}
	rc = assimp_import(j->path, buf, got, j->hint, &m, &eb);
	free(buf);
	if (!rc && import_dropped[0]) {
		mesh_free(&m);
		rc = errbuf_set(&eb, -EINVAL, "faces reference missing vertices (the importer says: "
				"%s)", import_dropped);
	}
	if (rc == -ENOMEM)
		return rc;
	if (rc ? mesh_ipc_encode_error(eb.msg, &msg, &len) : mesh_ipc_encode(&m, &msg, &len))
		return -ENOMEM;
	mesh_free(&m);
	return sandbox_write_all(out_fd, msg, len) ? 1 : 0;
}

/* MESH_PLY_CHECK_ENV=0 hands PLY files to assimp unchecked: only for
 * showing that the sandbox contains what the check would have refused
 * (tests/integration/hostile_files.sh). */
static int ply_check_disabled(void)
{
	const char *e = getenv(MESH_PLY_CHECK_ENV);

	return e && !strcmp(e, "0");
}

/* "PLY", "glTF", "FBX": the importer's name in messages. */
static void format_name(const char *ext, char *out, size_t n)
{
	size_t i;

	if (!strcasecmp(ext, "gltf") || !strcasecmp(ext, "glb")) {
		snprintf(out, n, "glTF");
		return;
	}
	for (i = 0; ext[i] && i + 1 < n; i++)
		out[i] = (char)toupper((unsigned char)ext[i]);
	out[i] = 0;
}

int mesh_assimp_load(const char *path, struct mesh *m, struct errbuf *eb)
{
	const char *dot = strrchr(path, '.'), *slash = strrchr(path, '/');
	char ext[16] = "", fmt[16];
	struct import_job job = { .path = path, .hint = ext };
	struct sandbox_opts opts = { 0 };
	enum sandbox_outcome o;
	struct stat st;
	uint8_t *out;
	size_t outlen;
	int fd, status, rc;

	memset(m, 0, sizeof(*m));
	if (dot && (!slash || dot > slash))
		for (size_t i = 0; dot[i + 1] && i + 1 < sizeof(ext); i++)
			ext[i] = (char)tolower((unsigned char)dot[i + 1]), ext[i + 1] = 0;
	format_name(ext, fmt, sizeof(fmt));
	if ((fd = open(path, O_RDONLY | O_CLOEXEC)) < 0)
		return errbuf_set(eb, -errno, "%s: cannot open: %s", path, strerror(errno));
	if (fstat(fd, &st) || !S_ISREG(st.st_mode)) {
		close(fd);
		return errbuf_set(eb, -EINVAL, "%s: not a regular file", path);
	}
	if (st.st_size == 0 || (unsigned long long)st.st_size > MESH_IO_MAX_FILE) {
		close(fd);
		return errbuf_set(eb, -EINVAL, "%s: %lld bytes: %s", path, (long long)st.st_size,
				  st.st_size ? "over the 1 GiB model file limit" : "an empty file");
	}
	job.size = (size_t)st.st_size;
	job.by_path = !strcmp(ext, "gltf");
	if (!strcmp(ext, "ply") && !ply_check_disabled()) {
		/* assimp believes PLY counts: check them against the data first */
		void *d = mmap(NULL, job.size, PROT_READ, MAP_PRIVATE, fd, 0);

		if (d == MAP_FAILED) {
			close(fd);
			return errbuf_set(eb, -EIO, "%s: cannot map: %s", path, strerror(errno));
		}
		rc = ply_check(d, job.size, path, eb);
		munmap(d, job.size);
		if (rc) {
			close(fd);
			return rc;
		}
	}
	o = sandbox_run(import_child, &job, fd, &opts, mesh_ipc_max_len(), &out, &outlen, &status);
	close(fd);
	if (o == SANDBOX_NO_CHILD)
		return errbuf_set(eb, -status, "%s: cannot start the %s importer: %s", path, fmt,
				  strerror(status));
	if (o == SANDBOX_MEM_LIMIT)
		return errbuf_set(eb, -EINVAL, "%s: the %s importer ran out of memory on this file "
				  "(limit %llu MiB) — the file is damaged or too big", path, fmt,
				  SANDBOX_AS_BYTES >> 20);
	if (o != SANDBOX_OK) {
		char how[80];

		sandbox_describe(o, status, how, sizeof(how));
		return errbuf_set(eb, -EINVAL, "%s: the %s importer failed on this file (%s) — the "
				  "file is damaged or not %s", path, fmt, how, fmt);
	}
	rc = mesh_ipc_decode(out, outlen, path, m, eb);
	free(out);
	return rc == -EPROTO ? -EINVAL : rc;
}
