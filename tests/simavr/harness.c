/* A small simavr harness for the firmware tests.
 *
 *   harness FIRMWARE.elf [MCU] [F_CPU]
 *
 * Loads the firmware into a simulated ATmega328P, puts UART0 on a pty (libsimavrparts'
 * uart_pty) and prints its path as the first stdout line: "PTY /dev/pts/N". The fixed
 * /tmp/simavr-uart0 link is shared by every instance, so tests use the printed name.
 * The simulation is paced to the wall clock (simavr alone runs ~2x fast), so the
 * firmware's millis() matches real time. Every change of the H-bridge pins (ports B and D)
 * is printed as "PIN <port><bit> <level> <microseconds>". Runs until killed; it does not
 * call uart_pty_stop() (that can hang in simavr 1.6), and dies with its parent.
 */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <time.h>

#include "avr_ioport.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "uart_pty.h"

static uart_pty_t uart_pty;
static avr_t *avr;

static double wall(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

static void pin_changed(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  const char *name = (const char *)param;
  printf("PIN %s %u %llu\n", name, value,
         (unsigned long long)(avr->cycle * 1000000ULL / avr->frequency));
  fflush(stdout);
}

static char pin_names[16][4];

int main(int argc, char **argv) {
  /* Die with the test process: an orphaned simulator would spin a core forever. */
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (argc < 2) {
    fprintf(stderr, "usage: %s FIRMWARE.elf [MCU] [F_CPU]\n", argv[0]);
    return 2;
  }
  elf_firmware_t f;
  memset(&f, 0, sizeof(f));
  if (elf_read_firmware(argv[1], &f) != 0) {
    fprintf(stderr, "harness: cannot read firmware %s\n", argv[1]);
    return 1;
  }
  strncpy(f.mmcu, argc > 2 ? argv[2] : "atmega328p", sizeof(f.mmcu) - 1);
  f.frequency = argc > 3 ? strtoul(argv[3], NULL, 10) : 16000000UL;
  avr = avr_make_mcu_by_name(f.mmcu);
  if (!avr) {
    fprintf(stderr, "harness: unknown MCU %s\n", f.mmcu);
    return 1;
  }
  avr_init(avr);
  avr_load_firmware(avr, &f);

  const char ports[2] = {'B', 'D'};
  for (int p = 0; p < 2; p++) {
    for (int bit = 0; bit < 8; bit++) {
      char *name = pin_names[p * 8 + bit];
      snprintf(name, 4, "%c%d", ports[p], bit);
      avr_irq_t *irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(ports[p]), bit);
      if (irq) avr_irq_register_notify(irq, pin_changed, name);
    }
  }

  uart_pty_init(avr, &uart_pty);
  uart_pty_connect(&uart_pty, '0');
  printf("PTY %s\n", uart_pty.port[0].slavename);
  fflush(stdout);

  double t0 = wall();
  unsigned long n = 0;
  for (;;) {
    int state = avr_run(avr);
    if (state == cpu_Done || state == cpu_Crashed) {
      fprintf(stderr, "harness: the AVR stopped (state %d)\n", state);
      return 3;
    }
    if ((++n & 0x3FF) == 0) {
      /* Pace: never let simulated time run ahead of the wall clock. */
      double ahead = (double)avr->cycle / avr->frequency - (wall() - t0);
      if (ahead > 0.0005) {
        struct timespec ts = {0, (long)(ahead * 1e9)};
        nanosleep(&ts, NULL);
      }
    }
  }
}
