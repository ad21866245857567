/* image_oiio.cpp - the small extern "C" shim over OpenImageIO that loads and
 * saves every image format the host and the emulator read or write. Loading
 * decodes in a sandboxed child (common/sandbox.h) into shared memory, so a
 * decoder crash or a decompression bomb cannot take the caller down. */
#include <OpenImageIO/imageio.h>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

extern "C" {
#include "common/image.h"
#include "common/image_header.h"
#include "common/sandbox.h"
}

using namespace OIIO;

/* What the decoder child sends back: "SFI1" + width, height, channels (the
 * pixels are in the shared memory fd), or "SFE1" + a message. */
struct image_reply {
	char magic[4];
	int32_t width, height, channels;
};

struct image_job {
	const char *path;
};

/* First line of an OpenImageIO error, printable ASCII only, bounded. */
static std::string first_line(const std::string &e)
{
	std::string r;

	for (char c : e) {
		if (c == '\n' || r.size() >= 200)
			break;
		r += (c >= 0x20 && c < 0x7f) ? c : ' ';
	}
	return r;
}

static int image_child_error(int out_fd, const std::string &msg)
{
	std::string m = "SFE1" + msg.substr(0, 300);

	return sandbox_write_all(out_fd, m.data(), m.size()) ? 1 : 0;
}

/* Child side: header, limits, decode into the shared memory fd (shm_fd). */
static int image_child(void *arg, int shm_fd, int out_fd)
{
	const struct image_job *j = (const struct image_job *)arg;

	OIIO::attribute("threads", 1);
	auto in = ImageInput::open(j->path);
	if (!in) {
		std::string e = first_line(OIIO::geterror());
		return image_child_error(out_fd, "cannot open image: " +
						 (e.empty() ? std::string("unknown format") : e));
	}
	const ImageSpec &spec = in->spec();
	int ch = spec.nchannels;
	int keep = ch >= 4 ? 4 : ch == 2 ? 1 : ch;
	if (spec.width <= 0 || spec.height <= 0 || ch <= 0 || spec.width > IMAGE_MAX_DIM ||
	    spec.height > IMAGE_MAX_DIM ||
	    (unsigned long long)spec.width * spec.height > IMAGE_MAX_PIXELS) {
		char m[200];

		snprintf(m, sizeof(m), "the header declares %dx%d pixels (%d channels): over the "
			 "limit of %d per side and %llu pixels in all, refused before decoding",
			 spec.width, spec.height, ch, IMAGE_MAX_DIM, IMAGE_MAX_PIXELS);
		return image_child_error(out_fd, m);
	}
	size_t n = (size_t)spec.width * spec.height * keep;
	if (ftruncate(shm_fd, (off_t)n))
		return -ENOMEM;
	void *px = mmap(NULL, n, PROT_READ | PROT_WRITE, MAP_SHARED, shm_fd, 0);
	if (px == MAP_FAILED)
		return -ENOMEM;
	in->threads(1);
	/* read the first `keep` channels as 8-bit, converting from any type; a
	 * decoder that skips missing scanlines or tiles says so in geterror() */
	bool ok = in->read_image(0, 0, 0, keep, TypeDesc::UINT8, px);
	std::string e = first_line(in->geterror());
	if (!ok || !e.empty())
		return image_child_error(out_fd, "truncated or damaged pixel data (" +
						 (e.empty() ? std::string("the decoder stopped early") : e) +
						 ")");
	in->close();
	struct image_reply r = { { 'S', 'F', 'I', '1' }, spec.width, spec.height, keep };
	return sandbox_write_all(out_fd, &r, sizeof(r)) ? 1 : 0;
}

extern "C" int image_load(const char *path, struct image *img, struct errbuf *eb)
{
	struct image_job job = { path };
	struct sandbox_opts opts = { IMAGE_MAX_PIXELS * 4, 1, 0 };
	struct image_reply r;
	struct stat st;
	uint8_t *out = NULL;
	size_t outlen = 0;
	int status = 0, shm, rc;
	void *px;

	memset(img, 0, sizeof(*img));
	if (stat(path, &st))
		return errbuf_set(eb, -errno, "%s: cannot open: %s", path, strerror(errno));
	if (!S_ISREG(st.st_mode))
		return errbuf_set(eb, -EINVAL, "%s: not a regular file", path);
	if (st.st_size == 0)
		return errbuf_set(eb, -EINVAL, "%s: an empty file, not an image", path);
	{
		uint8_t head[IMAGE_HEADER_BYTES];
		int fd = open(path, O_RDONLY | O_CLOEXEC);
		ssize_t n = fd < 0 ? -1 : pread(fd, head, sizeof(head), 0);

		if (fd >= 0)
			close(fd);
		if (n < 0)
			return errbuf_set(eb, -errno, "%s: cannot read: %s", path, strerror(errno));
		if ((rc = image_header_check(head, (size_t)n, path, eb)))
			return rc;
	}
	if ((shm = memfd_create("scanfit-image", MFD_CLOEXEC)) < 0)
		return errbuf_set(eb, -errno, "%s: no shared memory for decoding: %s", path,
				  strerror(errno));
	enum sandbox_outcome o = sandbox_run(image_child, &job, shm, &opts, 4096, &out, &outlen,
					     &status);
	if (o == SANDBOX_NO_CHILD) {
		close(shm);
		return errbuf_set(eb, -status, "%s: cannot start the image decoder: %s", path,
				  strerror(status));
	}
	if (o != SANDBOX_OK) {
		char how[80];

		close(shm);
		sandbox_describe(o, status, how, sizeof(how));
		return errbuf_set(eb, -EINVAL, "%s: the image decoder failed on this file (%s) — the "
				  "file is damaged or not an image", path, how);
	}
	if (outlen >= 4 && !memcmp(out, "SFE1", 4)) {
		std::string m((const char *)out + 4, outlen - 4);

		free(out);
		close(shm);
		return errbuf_set(eb, -EINVAL, "%s: %s", path, first_line(m).c_str());
	}
	if (outlen != sizeof(r)) {
		free(out);
		close(shm);
		return errbuf_set(eb, -EINVAL, "%s: the image decoder sent no image", path);
	}
	memcpy(&r, out, sizeof(r));
	free(out);
	size_t n = (size_t)(r.width > 0 ? r.width : 0) * (size_t)(r.height > 0 ? r.height : 0) *
		   (size_t)(r.channels > 0 ? r.channels : 0);
	if (memcmp(r.magic, "SFI1", 4) || (rc = image_alloc(img, r.width, r.height, r.channels)) ||
	    fstat(shm, &st) || (size_t)st.st_size != n) {
		image_free(img);
		close(shm);
		return errbuf_set(eb, -EINVAL, "%s: the image decoder sent an impossible image", path);
	}
	px = mmap(NULL, n, PROT_READ, MAP_SHARED, shm, 0);
	close(shm);
	if (px == MAP_FAILED) {
		image_free(img);
		return errbuf_set(eb, -ENOMEM, "%s: cannot map the decoded pixels", path);
	}
	memcpy(img->pixels, px, n);
	munmap(px, n);
	return 0;
}

struct save_job {
	const char *path;
	const struct image *img;
};

/* Child side of image_save: the OpenImageIO write; a refusal as "SFE1" + message. */
static int image_save_child(void *arg, int in_fd, int out_fd)
{
	const struct save_job *j = (const struct save_job *)arg;
	const struct image *img = j->img;
	const char *path = j->path;

	(void)in_fd;
	OIIO::attribute("threads", 1);
	auto out = ImageOutput::create(path);
	if (!out)
		return image_child_error(out_fd, "no image writer for this file name");
	ImageSpec spec(img->width, img->height, img->channels, TypeDesc::UINT8);
	std::string p(path);
	if (p.size() > 4 && p.compare(p.size() - 4, 4, ".exr") == 0)
		spec.set_format(TypeDesc::HALF);
	if (!out->open(path, spec))
		return image_child_error(out_fd, "cannot create: " + first_line(out->geterror()));
	if (!out->write_image(TypeDesc::UINT8, img->pixels)) {
		std::string e = first_line(out->geterror());
		out->close();
		return image_child_error(out_fd, "write failed: " + e);
	}
	if (!out->close())
		return image_child_error(out_fd, "close failed: " + first_line(out->geterror()));
	return 0;
}

/* OpenImageIO starts pool threads for some writes; a fork while one of them
 * holds a lock leaves the next decoder child stuck (seen: a TIFF load after a
 * TIFF save in one process timed out). So this process never runs an
 * OpenImageIO operation itself: writes happen in a forked child too (one
 * that may create files: no fd closing, no allow-list, the same limits). */
extern "C" int image_save(const char *path, const struct image *img, struct errbuf *eb)
{
	struct save_job job = { path, img };
	struct sandbox_opts opts = { 0, 1, 1 };
	uint8_t *out = NULL;
	size_t outlen = 0;
	int status = 0;
	enum sandbox_outcome o = sandbox_run(image_save_child, &job, -1, &opts, 4096, &out, &outlen,
					     &status);

	if (o == SANDBOX_OK && outlen >= 4 && !memcmp(out, "SFE1", 4)) {
		std::string m((const char *)out + 4, outlen - 4);

		free(out);
		return errbuf_set(eb, m.rfind("no image writer", 0) == 0 ? -EINVAL : -EIO, "%s: %s",
				  path, first_line(m).c_str());
	}
	free(out);
	if (o != SANDBOX_OK) {
		char how[80];

		sandbox_describe(o, status, how, sizeof(how));
		return errbuf_set(eb, -EIO, "%s: the image writer failed (%s)", path, how);
	}
	return 0;
}
