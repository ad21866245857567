# tests/bench/fit.mk - the fit's truth harness (fit_truth: emulated subjects
# with known landmarks; fit_eval: a fitted model against them) and
# `make bench-fit`, the fit's figures on 6+ subjects -> $(BUILDDIR)/bench/fit.json.

BENCHES += fit
BENCH_PROGS += $(BUILDDIR)/bench/bench_fit_time
FIT_TOOLS := $(BUILDDIR)/tests/fit_truth $(BUILDDIR)/tests/fit_eval

$(BUILDDIR)/tests/fit_truth: $(OBJDIR)/tests/bench/fit_truth_main.o $(TEST_HELPER_OBJS) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

$(BUILDDIR)/tests/fit_eval: $(OBJDIR)/tests/bench/fit_eval.o $(TEST_HELPER_OBJS) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

# built with the tests: tests/integration/fit_truth.sh runs them
all: $(FIT_TOOLS)
test-normal: $(FIT_TOOLS)

## bench-fit: the fit against the truth harness on 6+ subjects -> $(BUILDDIR)/bench/fit.json (BENCH_FIT_ARGS="--worst 5": the worst landmarks of each fit)
bench-fit: $(FIT_TOOLS) $(BUILDDIR)/scanfit
	@mkdir -p $(BUILDDIR)/bench
	$(Q)BUILDDIR=$(abspath $(BUILDDIR)) SHARED_DIR=$(SHARED_DIR) /usr/bin/python3 tests/bench/fit_bench.py $(BENCH_FIT_ARGS)

$(BUILDDIR)/bench/bench_fit_time: $(OBJDIR)/tests/bench/bench_fit_time.o $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

BENCHES += fit-time
FIT_TIME_DIR := $(BUILDDIR)/bench/fit-time-subject
ICT_DIR := $(SHARED_DIR)/data/ict-facekit

## bench-fit-time: CPU time of one thread for a full fit and a re-solve after one moved mark -> $(BUILDDIR)/bench/fit_time.json
bench-fit-time: $(BUILDDIR)/bench/bench_fit_time $(FIT_TOOLS) $(BUILDDIR)/scanfit
	@mkdir -p $(BUILDDIR)/bench
	$(Q)$(BUILDDIR)/tests/fit_truth --kind headgen --seed 2 --out $(FIT_TIME_DIR) > /dev/null
	$(Q)if [ -f $(ICT_DIR)/generic_neutral_mesh.obj ]; then \
		$(BUILDDIR)/scanfit annotate $(ICT_DIR)/generic_neutral_mesh.obj \
			--landmarks $(ICT_DIR)/landmarks68.json --out $(FIT_TIME_DIR)/ict.annot.json && \
		$(BUILDDIR)/bench/bench_fit_time $(BUILDDIR)/bench/fit_time.json $(FIT_TIME_DIR) \
			$(ICT_DIR)/generic_neutral_mesh.obj $(FIT_TIME_DIR)/ict.annot.json; \
	else echo "bench-fit-time: $(ICT_DIR) absent: built-in head only"; \
		$(BUILDDIR)/bench/bench_fit_time $(BUILDDIR)/bench/fit_time.json $(FIT_TIME_DIR); fi
