"""Robot and human models written once in CasADi. No FMI code lives here."""
