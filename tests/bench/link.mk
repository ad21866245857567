# tests/bench/link.mk - bench-link: 256 MiB downloads through the link and
# transfer layers over a pty and a socketpair, raw and zstd, beside plain
# bytes through the same paths, and downloads through the fault relay at
# 1e-4 / 1e-3 / 1e-2 flip + drop + duplicate rates against the clean relay
# (goals asserted: exits non-zero when one is missed); writes
# $(BUILDDIR)/bench/link.json. BENCH_LINK_LOSSY_ONLY=1 runs only the lossy
# rows, BENCH_LINK_LOSSY_MIB=N shortens them, BENCH_LINK_DEBUG=1 prints
# both links' counters per row, BENCH_LINK_NARROW=1 uses the 1024-frame
# window of a protocol 1.2 peer.

BENCHES += link
BENCH_LINK := $(BUILDDIR)/bench/bench_link
BENCH_PROGS += $(BENCH_LINK)

$(BENCH_LINK): $(call obj,tests/bench/bench_link.c) $(TEST_HELPER_OBJS) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

.PHONY: bench-link
## bench-link: 256 MiB link downloads over a pty and a socketpair vs raw bytes, plaintext and encrypted (paired links), lossy-line goodput -> $(BUILDDIR)/bench/link.json
bench-link: $(BENCH_LINK)
	@mkdir -p $(BUILDDIR)/bench
	$(Q)$(BENCH_LINK) $(BUILDDIR)/bench/link.json

# soak (also bench-soak, so make bench runs it): LINK_SOAK_N reconnects
# (default 500) at random cut points through itest_link_soak, 0 stuck
# sessions asserted; make test runs the same program with 12.
BENCHES += soak
LINK_SOAK_N ?= 500
.PHONY: soak bench-soak
## soak: 500 link reconnects at random cut points (line cut, host restart, host timeout), 0 stuck -> $(BUILDDIR)/bench/soak.json
soak: $(BUILDDIR)/tests/itest_link_soak
	@mkdir -p $(BUILDDIR)/bench
	$(Q)LINK_SOAK_N=$(LINK_SOAK_N) LINK_SOAK_JSON=$(BUILDDIR)/bench/soak.json \
		timeout $$(( $(LINK_SOAK_N) * 10 + 60 )) $(BUILDDIR)/tests/itest_link_soak
bench-soak: soak
