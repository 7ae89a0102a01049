// LeakSanitizer's suppressions, for every program that talks to PostgreSQL (linked into rams-server and the store
// tests; only sanitizer builds read them). libpqxx 6.4 (Debian 12) throws pqxx::broken_connection from a
// statement without freeing the PGresult libpq gave it: a leak inside the library, once per lost connection. The
// libraries have no frame pointers, so a stack shows their module names only. RAMS never holds a PGresult itself
// (every statement goes through libpqxx), so no leak of ours hides behind these.
extern "C" const char* __lsan_default_suppressions();
extern "C" const char* __lsan_default_suppressions() { return "leak:libpqxx-6.4.so\nleak:libpq.so\n"; }
