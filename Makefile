# libbond — plain GNU make.
#
#   make                 build/libbond.a, build/libbond.so, build/bond and the render plugin
#                        build/libbond-render.so that `bond render` loads and
#                        build/libbond-plot.so that the commands that plot load
#   make demo            install missing Debian packages, build, run the bundled models
#                        (CSV, SVG, and build/demo/fig4.html: the live report of Fig. 4)
#   make check           install missing Debian packages, build and run the test suite
#   make check-sanitize  the same suite built with AddressSanitizer and UBSan (build/asan/)
#   make valgrind        the test suite under valgrind
#   make install         PREFIX=/usr/local, DESTDIR honoured; make uninstall undoes it
#   make schema          regenerate docs/bondgraph.rng from `build/bond schema`
#   make bench           build bench/*.c into build/bench/ and run them (or bench/run)
#   make fuzz            libFuzzer on the loader, the expression parser and composition, 60 s
#                        each (FUZZ_SECONDS); make fuzz-long: an hour each
#   make clean
#
# WERROR=1 (the default, and what CI uses) turns warnings into errors; WERROR=0 does not.
# The build says one short line per file it makes ("CC build/obj/libbond/load.o"), nothing
# under make -s; V=1 shows the commands. Every target first checks the Debian packages
# (scripts/deps.sh: silent when they are there, names the missing ones otherwise).

VERSION := $(shell sed -n 's/.*define BG_VERSION "\(.*\)".*/\1/p' libbond/bond.h)
SOVERSION := $(firstword $(subst ., ,$(VERSION)))

PREFIX ?= /usr/local
BINDIR ?= $(PREFIX)/bin
LIBDIR ?= $(PREFIX)/lib
INCLUDEDIR ?= $(PREFIX)/include
MANDIR ?= $(PREFIX)/share/man
DOCDIR ?= $(PREFIX)/share/doc/libbond
DATADIR ?= $(PREFIX)/share/libbond
PKGCONFIGDIR ?= $(LIBDIR)/pkgconfig
DESTDIR ?=

CC ?= cc
AR ?= ar
INSTALL ?= install
PKG_CONFIG ?= pkg-config
CFLAGS ?= -O2 -g
LDFLAGS ?=
WERROR ?= 1

BUILD := build

# Quiet by default: $(call quiet,CC,$@) before a command prints "  CC  target" instead of it.
V ?= 0
ifeq ($(V),1)
quiet =
Q :=
else ifneq ($(findstring s,$(firstword -$(MAKEFLAGS))),)
quiet = @
Q := @
else
quiet = @printf '  %-4s %s\n' '$(1)' '$(2)';
Q := @
endif
# demo and check build in parallel (one job per core) unless the command line says -j.
JOBS = $(if $(filter -j%,$(MAKEFLAGS)),,-j$(shell nproc 2>/dev/null || echo 2))

# render/plugin.c is the entry of the render plugin only (render/plugin.h).
RENDER_SRC := $(filter-out render/plugin.c,$(wildcard render/*.c))
LIB_SRC := $(wildcard libbond/*.c) $(wildcard elements/*.c) $(RENDER_SRC)
# The CLI links libbond without the render stage; `bond render` dlopens it from the plugin.
# render/labels.c (names as drawn, no Graphviz) is in both: `bond plot` labels axes with it.
CORE_SRC := $(filter-out $(filter-out render/labels.c,$(RENDER_SRC)),$(LIB_SRC))
PLUGIN_SRC := $(RENDER_SRC) $(wildcard render/plugin.c)
# cli/plot_draw.c is the plot plugin's (cli/plot_plugin.h): PLplot is loaded only to draw.
PLOT_PLUGIN_SRC := cli/plot_draw.c
# cli/sweep_mpi.c is bond-mpi's: the same program with bond sweep on MPI ranks (mpicc links it).
MPI_SRC := cli/sweep_mpi.c
CLI_SRC := $(filter-out $(PLOT_PLUGIN_SRC) $(MPI_SRC),$(wildcard cli/*.c))
# The CLI's files that the tests link too (tests/test_csv.c).
CLI_TESTED_SRC := cli/csv.c
TEST_SRC := tests/run.c $(wildcard tests/test_*.c)
TEST_NAMES := $(patsubst tests/test_%.c,%,$(wildcard tests/test_*.c))
BENCH_SRC := $(wildcard bench/*.c)

# ---- FMU export (bond export-fmu) ------------------------------------------------------------
# fmu/describe.c (modelDescription.xml) is the CLI's. fmu/fmi2.h and fmu/fmu_runtime.c go into
# every FMU as text (C arrays in build/cli/fmu_assets.h, as report.js is) and are compiled at
# export time, with the model, into the FMU's binary. libzip writes the archive: bond export-fmu
# opens it with dlopen when it writes one (linked, it brought libcrypto into every command's
# start); its header is read at build time, and the tests link it to read FMUs back.
FMU_CLI_SRC := fmu/describe.c
CLI_SRC += $(FMU_CLI_SRC)
ZIP_LIBS = $(eval ZIP_LIBS := $(shell $(PKG_CONFIG) --libs libzip 2>/dev/null))$(ZIP_LIBS)
FMU_ASSETS_H := $(BUILD)/cli/fmu_assets.h

# libxml2 always; Graphviz once the render stage exists.
PKGS := libxml-2.0
ifneq ($(wildcard render/*.c),)
PKGS += libcgraph libgvc
endif

# Evaluated once, on first use (not at parse time): `make deps` must work before pkg-config
# and the -dev packages are installed.
PKG_CFLAGS = $(eval PKG_CFLAGS := $(shell $(PKG_CONFIG) --cflags $(PKGS) 2>/dev/null))$(PKG_CFLAGS)
PKG_LIBS = $(eval PKG_LIBS := $(shell $(PKG_CONFIG) --libs $(PKGS) 2>/dev/null))$(PKG_LIBS)
XML_LIBS = $(eval XML_LIBS := $(shell $(PKG_CONFIG) --libs libxml-2.0 2>/dev/null))$(XML_LIBS)
# PLplot draws the CLI's plots in the plot plugin; its cairo driver is a module PLplot loads.
PLPLOT_CFLAGS = $(eval PLPLOT_CFLAGS := $(shell $(PKG_CONFIG) --cflags plplot 2>/dev/null))$(PLPLOT_CFLAGS)
PLPLOT_LIBS = $(eval PLPLOT_LIBS := $(shell $(PKG_CONFIG) --libs plplot 2>/dev/null))$(PLPLOT_LIBS)
GRAPHVIZ_LIBS = $(eval GRAPHVIZ_LIBS := $(shell $(PKG_CONFIG) --libs libcgraph libgvc \
	2>/dev/null))$(GRAPHVIZ_LIBS)

# Debian ships no .pc files for SUNDIALS: by library name. KLU's headers are in suitesparse/.
SUNDIALS_CFLAGS := -I/usr/include/suitesparse
SUNDIALS_LIBS := -lsundials_idas -lsundials_kinsol -lsundials_nvecserial -lsundials_sunmatrixdense \
	-lsundials_sunlinsoldense -lsundials_sunmatrixsparse -lsundials_sunlinsolklu -lklu

# LAPACK(E) is not linked: linearize.c loads liblapacke.so.3 when it is first needed.

WARNINGS := -Wall -Wextra -Wshadow -Wstrict-prototypes -Wmissing-prototypes
ifeq ($(WERROR),1)
WARNINGS += -Werror
endif

# C11 plus POSIX.1-2008 (clock_gettime, isatty, mkdtemp, popen for the CLI, tests and benches).
BASE_CFLAGS = -std=c11 -D_POSIX_C_SOURCE=200809L $(WARNINGS) $(PKG_CFLAGS) $(SUNDIALS_CFLAGS) \
	-MMD -MP
LIBS = $(PKG_LIBS) $(SUNDIALS_LIBS) -lm -ldl
# The CLI: no Graphviz (the render plugin brings it). Its dependencies are linked statically
# when their .a files are there (Debian ships them): as ~20 shared libraries (libxml2 pulls
# ICU and libstdc++; SUNDIALS and KLU are ten small ones) the dynamic loader alone took ~10 ms
# of every command. STATIC_CLI=0 links them dynamically. The CLI holds all of libbond (whole
# archive) and exports only its symbols (bg_*, ex_*) to the plugin, so that the static copies
# of libxml2, ICU and libstdc++ never interpose on shared ones the plugin's Graphviz may load.
have_static = $(filter /%,$(shell $(CC) -print-file-name=$(1) 2>/dev/null))
STATIC_CLI ?= $(eval STATIC_CLI := $(if $(and $(call have_static,libxml2.a),$(call \
	have_static,libicuuc.a),$(call have_static,libsundials_idas.a),$(call \
	have_static,libklu.a)),1,0))$(STATIC_CLI)
XML_STATIC_LIBS = $(eval XML_STATIC_LIBS := $(filter-out -lm,$(shell $(PKG_CONFIG) --libs \
	--static libxml-2.0 2>/dev/null)))$(XML_STATIC_LIBS)
SUITESPARSE_LIBS := -lamd -lcolamd -lbtf -lsuitesparseconfig
CLI_DYNAMIC_LIBS = $(XML_LIBS) $(SUNDIALS_LIBS) -lm -ldl
CLI_STATIC_LIBS = -Wl,-Bstatic $(XML_STATIC_LIBS) $(SUNDIALS_LIBS) $(SUITESPARSE_LIBS) -lstdc++ \
	-Wl,-Bdynamic -lm -ldl
CLI_LIBS = $(if $(filter 1,$(STATIC_CLI)),$(CLI_STATIC_LIBS),$(CLI_DYNAMIC_LIBS))
CLI_EXPORTS := '-Wl,--export-dynamic-symbol=bg_*' '-Wl,--export-dynamic-symbol=ex_*'
# $(1): the CLI's objects, $(2): the libbond archive without render/, $(3): the libraries.
CLI_LINK = $(CLI_EXPORTS) $(1) -Wl,--whole-archive $(2) -Wl,--no-whole-archive $(3)
TEST_INCLUDES := -Itests -Ilibbond -I$(BUILD)/tests
# Every tests/test_NAME.c sees the prototypes of all suites (-Wmissing-prototypes).
TEST_SUITE_DECLS := -include $(BUILD)/tests/suite_decls.h

SANITIZE := -fsanitize=address,undefined -fno-omit-frame-pointer
SAN_CFLAGS := -O1 -g
SAN_ENV := ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp

# The library's files are compiled once, position-independent: libbond.a, libbond.so, the
# CLI's libbond-core.a and the render plugin are all made of the same objects.
LIB_OBJ := $(LIB_SRC:%.c=$(BUILD)/pic/%.o)
PIC_OBJ := $(LIB_OBJ)
CORE_OBJ := $(CORE_SRC:%.c=$(BUILD)/pic/%.o)
PLUGIN_OBJ := $(PLUGIN_SRC:%.c=$(BUILD)/pic/%.o)
CLI_OBJ := $(CLI_SRC:%.c=$(BUILD)/obj/%.o)
TEST_OBJ := $(TEST_SRC:%.c=$(BUILD)/obj/%.o)
CLI_TESTED_OBJ := $(CLI_TESTED_SRC:%.c=$(BUILD)/obj/%.o)
SAN_LIB_OBJ := $(LIB_SRC:%.c=$(BUILD)/asan/pic/%.o)
SAN_CORE_OBJ := $(CORE_SRC:%.c=$(BUILD)/asan/pic/%.o)
SAN_PLUGIN_OBJ := $(PLUGIN_SRC:%.c=$(BUILD)/asan/pic/%.o)
SAN_CLI_OBJ := $(CLI_SRC:%.c=$(BUILD)/asan/obj/%.o)
SAN_TEST_OBJ := $(TEST_SRC:%.c=$(BUILD)/asan/obj/%.o)
SAN_CLI_TESTED_OBJ := $(CLI_TESTED_SRC:%.c=$(BUILD)/asan/obj/%.o)
PLOT_PLUGIN_OBJ := $(PLOT_PLUGIN_SRC:%.c=$(BUILD)/pic/%.o)
SAN_PLOT_PLUGIN_OBJ := $(PLOT_PLUGIN_SRC:%.c=$(BUILD)/asan/pic/%.o)
BENCH_OBJ := $(BENCH_SRC:%.c=$(BUILD)/obj/%.o)
BENCH_BIN := $(BENCH_SRC:bench/%.c=$(BUILD)/bench/%)

STATIC_LIB := $(BUILD)/libbond.a
SHARED_LIB := $(BUILD)/libbond.so
CORE_LIB := $(BUILD)/libbond-core.a
PLUGIN := $(BUILD)/libbond-render.so
PLOT_PLUGIN := $(BUILD)/libbond-plot.so
CLI := $(BUILD)/bond
# bond-mpi, built with `all` where mpicc is (OpenMPI: scripts/deps.sh lists it); MPI=0 skips it.
MPICC ?= mpicc
MPI ?= $(if $(shell command -v $(MPICC) 2>/dev/null),1,0)
MPI_CLI := $(if $(filter 1,$(MPI)),$(BUILD)/bond-mpi)
# Where the installed CLI looks for the plugin (after the directory of its own executable).
PLUGIN_DIR := $(LIBDIR)/libbond
CLI_CONFIG_H := $(BUILD)/cli/config.h
TEST_RUN := $(BUILD)/tests/run
SUITES_H := $(BUILD)/tests/suites.h
SUITE_DECLS_H := $(BUILD)/tests/suite_decls.h

# The models `make demo` runs: top-level runnable graphs only (skipped while missing).
DEMO_MODELS ?= graphs/fig2.xml graphs/fig3.xml graphs/fig4.xml:30 graphs/fig4-basis2.xml:30
DEMO_T ?= 20
# The models `make demo` also writes a live HTML report of (bond report), MODEL:T each.
DEMO_REPORTS ?= graphs/fig4.xml:30

# The test runner finds the repository and the CLI through these.
# Native kernels the tests compile go to build/, not to the user's ~/.cache.
TEST_ENV = BG_ROOT=$(CURDIR) BG_BOND=$(CURDIR)/$(1) BG_CACHE_DIR=$(CURDIR)/$(BUILD)/cache \
	BG_BOND_MPI=$(if $(MPI_CLI),$(CURDIR)/$(MPI_CLI))

.PHONY: bench-large all lib demo check check-run check-sanitize check-sanitize-run valgrind deps install fuzz \
	fuzz-long fuzz-run \
	uninstall clean bench schema FORCE
.DEFAULT_GOAL := all
.SECONDARY: $(BENCH_OBJ)

all: lib $(CLI) $(MPI_CLI) $(PLUGIN) $(PLOT_PLUGIN)
lib: $(STATIC_LIB) $(SHARED_LIB)

# ---- Packages ------------------------------------------------------------------------------
# scripts/deps.sh holds the list (CI installs the same one). Silent and fast when complete.
deps:
	@sh scripts/deps.sh

# demo and check first ensure the packages, then build in a fresh make so that pkg-config is
# asked only once the packages are there; that make runs a job per core unless -j was given.
demo: deps
	@$(MAKE) --no-print-directory $(JOBS) all
	@sh scripts/demo.sh $(CLI) $(BUILD)/demo $(DEMO_T) $(DEMO_MODELS)
	@sh scripts/demo_sweep.sh $(CLI) $(BUILD)/demo graphs/fig4.xml
	@for item in $(DEMO_REPORTS); do \
	    model=$${item%%:*}; t=$${item#*:}; page=$(BUILD)/demo/$$(basename $$model .xml).html; \
	    [ -f "$$model" ] || continue; \
	    echo "== $$model: report -t $$t"; \
	    ./$(CLI) report "$$model" -t "$$t" -o "$$page" || exit 1; \
	    echo "demo: the live report (drawing, trajectories, equations, audit) in $$page"; \
	done

check: deps
	@$(MAKE) --no-print-directory $(JOBS) check-run

# The tests run one at a time whatever -j says: they are one program.
check-run: $(TEST_RUN) $(CLI) $(MPI_CLI) $(PLUGIN) $(PLOT_PLUGIN)
	$(Q)$(call TEST_ENV,$(CLI)) ./$(TEST_RUN)

check-sanitize: deps
	@$(MAKE) --no-print-directory $(JOBS) check-sanitize-run

check-sanitize-run: $(BUILD)/asan/run $(BUILD)/asan/bond $(BUILD)/asan/libbond-render.so \
	$(BUILD)/asan/libbond-plot.so
	$(Q)$(SAN_ENV) $(call TEST_ENV,$(BUILD)/asan/bond) ./$(BUILD)/asan/run

valgrind:
	@sh scripts/deps.sh valgrind
	@$(MAKE) --no-print-directory $(TEST_RUN) $(CLI) $(PLUGIN) $(PLOT_PLUGIN)
	$(call TEST_ENV,$(CLI)) valgrind --error-exitcode=1 --leak-check=full --suppressions=tests/valgrind.supp -q ./$(TEST_RUN)

# Each bench/NAME.c is a program build/bench/NAME; bench/run, when there is one, runs them
# (otherwise each runs with its defaults).
# Coverage-guided fuzzing with libFuzzer (clang), AddressSanitizer and UBSan, one target at a
# time (tests/fuzz/fuzz_*.c): the loader and every stage after it (load), the expression parser
# and its print -> parse round trip (expr), and composition, a composite with its parts
# (compose). `make fuzz` runs each FUZZ_SECONDS (60), `make fuzz-long` an hour each. Seeds: the
# bundled models, the bad files and tests/fuzz/corpus_*; what libFuzzer finds new goes to
# build/fuzz/TARGET/, never into tests/. A crash, leak, UB report, hang (FUZZ_TIMEOUT s on one
# input) or out-of-memory fails the target, leaving build/fuzz/TARGET-crash-* (or -leak-,
# -timeout-, -oom-): add it to tests/fuzz/corpus_TARGET/ and `make check` replays it from then
# on. To keep a corpus small after a long run, minimise it into a fresh directory:
#   build/fuzz/fuzz_expr -merge=1 NEW tests/fuzz/corpus_expr build/fuzz/expr
FUZZ_SECONDS ?= 60
FUZZ_LONG_SECONDS ?= 3600
FUZZ_TIMEOUT ?= 30
FUZZ_CC ?= clang
FUZZ_TARGETS := load expr compose
FUZZ_CFLAGS = -std=c11 -D_POSIX_C_SOURCE=200809L -g -O1 -fno-omit-frame-pointer \
	$(PKG_CFLAGS) $(SUNDIALS_CFLAGS) -MMD -MP
# The library is compiled once for the three targets (fuzzer-no-link: coverage, no main).
FUZZ_OBJ := $(LIB_SRC:%.c=$(BUILD)/fuzz/obj/%.o)
FUZZ_BIN := $(FUZZ_TARGETS:%=$(BUILD)/fuzz/fuzz_%)
.SECONDARY: $(FUZZ_OBJ)
FUZZ_SEEDS_load := graphs tests/models tests/bad tests/fuzz/corpus_load
FUZZ_SEEDS_expr := tests/fuzz/corpus_expr
FUZZ_SEEDS_compose := tests/fuzz/corpus_compose
# $(1): target, $(2): seconds. The first directory is the one libFuzzer writes to.
FUZZ_RUN = mkdir -p $(BUILD)/fuzz/$(1) && $(SAN_ENV) $(BUILD)/fuzz/fuzz_$(1) \
	-max_total_time=$(2) -timeout=$(FUZZ_TIMEOUT) -print_final_stats=1 \
	-artifact_prefix=$(BUILD)/fuzz/$(1)- $(BUILD)/fuzz/$(1) $(FUZZ_SEEDS_$(1))

# As check does: the packages first (clang and its libFuzzer runtime), then a fresh make.
fuzz:
	@sh scripts/deps.sh --fuzz
	@$(MAKE) --no-print-directory fuzz-run FUZZ_RUN_SECONDS=$(FUZZ_SECONDS)

fuzz-long:
	@sh scripts/deps.sh --fuzz
	@$(MAKE) --no-print-directory fuzz-run FUZZ_RUN_SECONDS=$(FUZZ_LONG_SECONDS)

fuzz-run: $(FUZZ_BIN)
	$(foreach target,$(FUZZ_TARGETS),$(call FUZZ_RUN,$(target),$(FUZZ_RUN_SECONDS)) &&) true

$(BUILD)/fuzz/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(call quiet,CC,$@)$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link,address,undefined -c -o $@ $<

$(BUILD)/fuzz/fuzz_%: tests/fuzz/fuzz_%.c $(FUZZ_OBJ)
	$(call quiet,LD,$@)$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer,address,undefined -o $@ $< $(FUZZ_OBJ) $(LIBS)

bench: all $(BENCH_BIN)
	@if [ -x bench/run ]; then bench/run; \
	elif [ -n "$(BENCH_BIN)" ]; then for b in $(BENCH_BIN); do echo "== $$b"; ./$$b || exit 1; done; \
	else echo "bench: no benchmarks yet"; fi

# The same with the 10^6-stage chain (a few minutes, a few GiB of disk in build/bench/).
bench-large: all $(BENCH_BIN)
	@BENCH_LARGE=1 bench/run

# docs/bondgraph.rng is a copy of the schema the loader validates against.
schema: docs/bondgraph.rng
docs/bondgraph.rng: $(CLI)
	$(call quiet,GEN,$@)./$(CLI) schema > $@.tmp && mv $@.tmp $@

# ---- Objects --------------------------------------------------------------------------------
# Every object waits for the package check (order-only: it never makes one out of date).
# -fno-semantic-interposition: PIC code that still inlines and calls its own functions
# directly, as the executables' code does.
PIC_CFLAGS := -fPIC -fno-semantic-interposition

$(BUILD)/obj/%.o: %.c | deps
	@mkdir -p $(@D)
	$(call quiet,CC,$@)$(CC) $(BASE_CFLAGS) $(CFLAGS) -c $< -o $@

$(BUILD)/pic/%.o: %.c | deps
	@mkdir -p $(@D)
	$(call quiet,CC,$@)$(CC) $(BASE_CFLAGS) $(CFLAGS) $(PIC_CFLAGS) -c $< -o $@

$(BUILD)/asan/obj/%.o: %.c | deps
	@mkdir -p $(@D)
	$(call quiet,CC,$@)$(CC) $(BASE_CFLAGS) $(SAN_CFLAGS) $(SANITIZE) -c $< -o $@

$(BUILD)/asan/pic/%.o: %.c | deps
	@mkdir -p $(@D)
	$(call quiet,CC,$@)$(CC) $(BASE_CFLAGS) $(SAN_CFLAGS) $(SANITIZE) $(PIC_CFLAGS) -c $< -o $@

$(CLI_OBJ) $(SAN_CLI_OBJ): BASE_CFLAGS += -Ilibbond -I$(BUILD)/cli
$(PLOT_PLUGIN_OBJ) $(SAN_PLOT_PLUGIN_OBJ): BASE_CFLAGS += -Ilibbond $(PLPLOT_CFLAGS)
$(CLI_OBJ) $(SAN_CLI_OBJ): $(CLI_CONFIG_H)

# The plugin directory compiled into the CLI; rewritten only when LIBDIR changes.
$(CLI_CONFIG_H): FORCE
	@mkdir -p $(@D)
	@printf '#define BG_PLUGIN_DIR "%s"\n' '$(PLUGIN_DIR)' > $@.tmp
	@if cmp -s $@.tmp $@; then rm -f $@.tmp; else mv $@.tmp $@; fi
# bond report writes its script and style into every page: cli/report.js and cli/report.css
# as C arrays (od and sed, no xxd), each ending with a NUL.
REPORT_ASSETS_H := $(BUILD)/cli/report_assets.h
$(REPORT_ASSETS_H): cli/report.js cli/report.css
	@mkdir -p $(@D)
	$(call quiet,GEN,$@)for asset in js css; do \
	    printf 'static const char report_%s[] = {\n' $$asset; \
	    od -An -v -tx1 cli/report.$$asset | sed -e 's/ *\([0-9a-f][0-9a-f]\)/0x\1,/g'; \
	    printf '0x00};\n'; \
	done > $@.tmp && mv $@.tmp $@
$(BUILD)/obj/cli/cmd_report.o $(BUILD)/asan/obj/cli/cmd_report.o: $(REPORT_ASSETS_H)
# The FMU's runtime and header as C arrays, each ending with a NUL.
$(FMU_ASSETS_H): fmu/fmi2.h fmu/fmu_runtime.c
	@mkdir -p $(@D)
	$(call quiet,GEN,$@)for asset in fmi2_h:fmu/fmi2.h runtime_c:fmu/fmu_runtime.c; do \
	    printf 'static const char fmu_asset_%s[] = {\n' $${asset%%:*}; \
	    od -An -v -tx1 $${asset#*:} | sed -e 's/ *\([0-9a-f][0-9a-f]\)/0x\1,/g'; \
	    printf '0x00};\n'; \
	done > $@.tmp && mv $@.tmp $@
$(BUILD)/obj/cli/cmd_export_fmu.o $(BUILD)/asan/obj/cli/cmd_export_fmu.o: $(FMU_ASSETS_H)
$(TEST_RUN) $(BUILD)/asan/run: LIBS += $(ZIP_LIBS)
$(TEST_OBJ) $(SAN_TEST_OBJ): BASE_CFLAGS += $(TEST_INCLUDES)
$(filter-out %/run.o,$(TEST_OBJ) $(SAN_TEST_OBJ)): BASE_CFLAGS += $(TEST_SUITE_DECLS)
$(filter-out %/run.o,$(TEST_OBJ) $(SAN_TEST_OBJ)): $(SUITE_DECLS_H)

# One SUITE(name) line per tests/test_NAME.c, and the prototypes of the suite functions;
# each rewritten only when the list changes.
$(SUITES_H): FORCE
	@mkdir -p $(@D)
	@printf '%s\n' $(foreach name,$(TEST_NAMES),'SUITE($(name))') > $@.tmp
	@if cmp -s $@.tmp $@; then rm -f $@.tmp; else mv $@.tmp $@; fi
$(SUITE_DECLS_H): FORCE
	@mkdir -p $(@D)
	@printf '%s\n' $(foreach name,$(TEST_NAMES),'void suite_$(name)(void);') > $@.tmp
	@if cmp -s $@.tmp $@; then rm -f $@.tmp; else mv $@.tmp $@; fi
$(BUILD)/obj/tests/run.o $(BUILD)/asan/obj/tests/run.o: $(SUITES_H)

# ---- Libraries and programs -----------------------------------------------------------------
$(STATIC_LIB): $(LIB_OBJ)
	@mkdir -p $(@D)
	@rm -f $@
	$(call quiet,AR,$@)$(AR) rcs $@ $^

$(SHARED_LIB): $(PIC_OBJ)
	@mkdir -p $(@D)
	$(call quiet,LD,$@)$(CC) -shared -Wl,-soname,libbond.so.$(SOVERSION) -Wl,--no-undefined $(LDFLAGS) -o $@ $^ \
	    $(LIBS)

$(CORE_LIB): $(CORE_OBJ)
	@mkdir -p $(@D)
	@rm -f $@
	$(call quiet,AR,$@)$(AR) rcs $@ $^

$(CLI): $(CLI_OBJ) $(CORE_LIB)
	$(call quiet,LD,$@)$(CC) $(LDFLAGS) -o $@ $(call CLI_LINK,$(CLI_OBJ),$(CORE_LIB),$(CLI_LIBS))

$(BUILD)/obj/cli/sweep_mpi.o: cli/sweep_mpi.c | deps
	@mkdir -p $(@D)
	$(call quiet,CC,$@)$(MPICC) $(BASE_CFLAGS) -Ilibbond -I$(BUILD)/cli $(CFLAGS) -c $< -o $@

$(BUILD)/bond-mpi: $(CLI_OBJ) $(BUILD)/obj/cli/sweep_mpi.o $(CORE_LIB)
	$(call quiet,LD,$@)$(MPICC) $(LDFLAGS) -o $@ $(call CLI_LINK,$(CLI_OBJ) $(BUILD)/obj/cli/sweep_mpi.o,$(CORE_LIB),$(CLI_LIBS))

# Undefined libbond symbols in the plugin resolve to the CLI's (CLI_EXPORTS).
$(PLUGIN): $(PLUGIN_OBJ)
	@mkdir -p $(@D)
	$(call quiet,LD,$@)$(CC) -shared $(LDFLAGS) -o $@ $^ $(GRAPHVIZ_LIBS) -lm

# The plot plugin: cli/plot_draw.c and PLplot, loaded by the commands that draw.
$(PLOT_PLUGIN): $(PLOT_PLUGIN_OBJ)
	@mkdir -p $(@D)
	$(call quiet,LD,$@)$(CC) -shared $(LDFLAGS) -o $@ $^ $(PLPLOT_LIBS) -lm

$(TEST_RUN): $(TEST_OBJ) $(CLI_TESTED_OBJ) $(STATIC_LIB)
	@mkdir -p $(@D)
	$(call quiet,LD,$@)$(CC) $(LDFLAGS) -o $@ $^ $(LIBS)

$(BUILD)/bench/%: $(BUILD)/obj/bench/%.o $(STATIC_LIB)
	@mkdir -p $(@D)
	$(call quiet,LD,$@)$(CC) $(LDFLAGS) -o $@ $^ $(LIBS)

$(BUILD)/asan/libbond.a: $(SAN_LIB_OBJ)
	@rm -f $@
	$(call quiet,AR,$@)$(AR) rcs $@ $^

$(BUILD)/asan/libbond-core.a: $(SAN_CORE_OBJ)
	@rm -f $@
	$(call quiet,AR,$@)$(AR) rcs $@ $^

$(BUILD)/asan/bond: $(SAN_CLI_OBJ) $(BUILD)/asan/libbond-core.a
	$(call quiet,LD,$@)$(CC) $(SANITIZE) $(LDFLAGS) -o $@ \
	    $(call CLI_LINK,$(SAN_CLI_OBJ),$(BUILD)/asan/libbond-core.a,$(CLI_DYNAMIC_LIBS))

$(BUILD)/asan/libbond-render.so: $(SAN_PLUGIN_OBJ)
	$(call quiet,LD,$@)$(CC) -shared $(SANITIZE) $(LDFLAGS) -o $@ $^ $(GRAPHVIZ_LIBS) -lm

$(BUILD)/asan/libbond-plot.so: $(SAN_PLOT_PLUGIN_OBJ)
	$(call quiet,LD,$@)$(CC) -shared $(SANITIZE) $(LDFLAGS) -o $@ $^ $(PLPLOT_LIBS) -lm

$(BUILD)/asan/run: $(SAN_TEST_OBJ) $(SAN_CLI_TESTED_OBJ) $(BUILD)/asan/libbond.a
	$(call quiet,LD,$@)$(CC) $(SANITIZE) $(LDFLAGS) -o $@ $^ $(LIBS)

# ---- Install --------------------------------------------------------------------------------
# The header goes to include/libbond/bond.h and libbond.pc adds -I$(includedir): programs
# write #include <libbond/bond.h>. libbond-static.pc links libbond.a (its dependencies stay
# the system's shared libraries). Besides them: docs/format.md in DOCDIR, the schema and the
# valgrind suppressions of Graphviz's and fontconfig's leaks in DATADIR, and the man page
# with those paths.
PC_REQUIRES := $(PKGS)
# A directory under the prefix is written relative to ${prefix}, and ${prefix} relative to
# the .pc file's own directory when PKGCONFIGDIR is under PREFIX: an install moved as a whole
# (or into DESTDIR) is found through PKG_CONFIG_PATH alone.
PC_DIR = $(patsubst $(PREFIX)/%,$${prefix}/%,$(1))
empty :=
PC_UP = $(subst $(empty) ,/,$(patsubst %,..,$(subst /, ,$(patsubst $(PREFIX)/%,%,$(PKGCONFIGDIR)))))
PC_PREFIX = $(if $(filter $(PREFIX)/%,$(PKGCONFIGDIR)),$${pcfiledir}/$(PC_UP),$(PREFIX))
PC_FILES := $(BUILD)/libbond.pc $(BUILD)/libbond-static.pc

$(PC_FILES): $(BUILD)/%.pc: %.pc.in FORCE
	@mkdir -p $(@D)
	@sed -e 's|@PREFIX@|$(PC_PREFIX)|g' -e 's|@LIBDIR@|$(call PC_DIR,$(LIBDIR))|g' \
	    -e 's|@INCLUDEDIR@|$(call PC_DIR,$(INCLUDEDIR))|g' -e 's|@VERSION@|$(VERSION)|g' \
	    -e 's|@REQUIRES_PRIVATE@|$(PC_REQUIRES)|g' \
	    -e 's|@LIBS_PRIVATE@|$(SUNDIALS_LIBS) -lm -ldl|g' $< > $@.tmp
	@if cmp -s $@.tmp $@; then rm -f $@.tmp; else mv $@.tmp $@; fi

# The man page names the installed documents: docs/bond.1 says /usr/local/share/...
$(BUILD)/bond.1: docs/bond.1 FORCE
	@mkdir -p $(@D)
	@sed -e 's|/usr/local/share/doc/libbond|$(DOCDIR)|g' \
	    -e 's|/usr/local/share/libbond|$(DATADIR)|g' docs/bond.1 > $@.tmp
	@if cmp -s $@.tmp $@; then rm -f $@.tmp; else mv $@.tmp $@; fi

install: all $(PC_FILES) $(BUILD)/bond.1
	$(INSTALL) -d $(DESTDIR)$(BINDIR) $(DESTDIR)$(LIBDIR) $(DESTDIR)$(INCLUDEDIR)/libbond \
	    $(DESTDIR)$(PKGCONFIGDIR) $(DESTDIR)$(MANDIR)/man1 $(DESTDIR)$(DOCDIR) \
	    $(DESTDIR)$(DATADIR)
	$(INSTALL) -m 755 $(CLI) $(DESTDIR)$(BINDIR)/bond
	$(INSTALL) -d $(DESTDIR)$(PLUGIN_DIR)
	$(INSTALL) -m 755 $(PLUGIN) $(DESTDIR)$(PLUGIN_DIR)/libbond-render.so
	$(INSTALL) -m 755 $(PLOT_PLUGIN) $(DESTDIR)$(PLUGIN_DIR)/libbond-plot.so
	$(INSTALL) -m 644 $(STATIC_LIB) $(DESTDIR)$(LIBDIR)/libbond.a
	$(INSTALL) -m 755 $(SHARED_LIB) $(DESTDIR)$(LIBDIR)/libbond.so.$(VERSION)
	ln -sf libbond.so.$(VERSION) $(DESTDIR)$(LIBDIR)/libbond.so.$(SOVERSION)
	ln -sf libbond.so.$(SOVERSION) $(DESTDIR)$(LIBDIR)/libbond.so
	$(INSTALL) -m 644 libbond/bond.h $(DESTDIR)$(INCLUDEDIR)/libbond/bond.h
	$(INSTALL) -m 644 $(PC_FILES) $(DESTDIR)$(PKGCONFIGDIR)
	$(INSTALL) -m 644 $(BUILD)/bond.1 $(DESTDIR)$(MANDIR)/man1/bond.1
	$(INSTALL) -m 644 docs/format.md $(DESTDIR)$(DOCDIR)/format.md
	$(INSTALL) -m 644 docs/bondgraph.rng $(DESTDIR)$(DATADIR)/bondgraph.rng
	$(INSTALL) -m 644 tests/valgrind.supp $(DESTDIR)$(DATADIR)/valgrind.supp

uninstall:
	rm -f $(DESTDIR)$(BINDIR)/bond $(DESTDIR)$(LIBDIR)/libbond.a \
	    $(DESTDIR)$(LIBDIR)/libbond.so.$(VERSION) $(DESTDIR)$(LIBDIR)/libbond.so.$(SOVERSION) \
	    $(DESTDIR)$(LIBDIR)/libbond.so $(DESTDIR)$(INCLUDEDIR)/libbond/bond.h \
	    $(DESTDIR)$(PKGCONFIGDIR)/libbond.pc $(DESTDIR)$(PKGCONFIGDIR)/libbond-static.pc \
	    $(DESTDIR)$(MANDIR)/man1/bond.1 \
	    $(DESTDIR)$(PLUGIN_DIR)/libbond-render.so $(DESTDIR)$(PLUGIN_DIR)/libbond-plot.so \
	    $(DESTDIR)$(DOCDIR)/format.md $(DESTDIR)$(DATADIR)/bondgraph.rng \
	    $(DESTDIR)$(DATADIR)/valgrind.supp
	-rmdir $(DESTDIR)$(INCLUDEDIR)/libbond $(DESTDIR)$(PLUGIN_DIR) $(DESTDIR)$(DOCDIR) \
	    $(DESTDIR)$(DATADIR) 2>/dev/null

clean:
	rm -rf $(BUILD)

FORCE:

-include $(patsubst %.o,%.d,$(LIB_OBJ) $(PIC_OBJ) $(PLUGIN_OBJ) $(CLI_OBJ) $(TEST_OBJ) \
	$(PLOT_PLUGIN_OBJ) $(SAN_PLOT_PLUGIN_OBJ) \
	$(BENCH_OBJ) $(SAN_LIB_OBJ) $(SAN_CLI_OBJ) $(SAN_PLUGIN_OBJ) $(SAN_TEST_OBJ) $(FUZZ_OBJ) \
	$(FUZZ_BIN:%=%.o))
