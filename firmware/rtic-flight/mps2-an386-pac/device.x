/* Interrupt lines of the mps2-an386 that `__INTERRUPTS` names: each falls back to
   cortex-m-rt's DefaultHandler unless the application (or RTIC, for a dispatcher) defines
   a handler of the same name. */
PROVIDE(UART0RX = DefaultHandler);
PROVIDE(UART0TX = DefaultHandler);
PROVIDE(UART1RX = DefaultHandler);
PROVIDE(UART1TX = DefaultHandler);
PROVIDE(UART2RX = DefaultHandler);
PROVIDE(UART2TX = DefaultHandler);
PROVIDE(TIMER0 = DefaultHandler);
PROVIDE(TIMER1 = DefaultHandler);
PROVIDE(DUALTIMER = DefaultHandler);
PROVIDE(UARTOVF = DefaultHandler);
PROVIDE(ETHERNET = DefaultHandler);
PROVIDE(UART3RX = DefaultHandler);
PROVIDE(UART3TX = DefaultHandler);
PROVIDE(UART4RX = DefaultHandler);
PROVIDE(UART4TX = DefaultHandler);
