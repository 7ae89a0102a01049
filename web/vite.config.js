import { defineConfig } from 'vite';

// Served by rams-server from web/dist/: relative asset paths, no external URLs.
export default defineConfig({
  base: './',
  build: { outDir: 'dist', emptyOutDir: true, assetsInlineLimit: 0, chunkSizeWarningLimit: 200 },
  server: { proxy: { '/api': 'http://127.0.0.1:18180', '/ws': { target: 'ws://127.0.0.1:18180', ws: true } } },
});
