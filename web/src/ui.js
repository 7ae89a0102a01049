// Shared bits of the page: the notice line, confirmation dialog, operator actions.
import { ApiError } from './api.js';

let noticeTimer;

export function notify(text, kind = 'info') {
  const notice = document.getElementById('notice');
  notice.textContent = text;
  notice.className = `notice ${kind}`;
  notice.hidden = false;
  clearTimeout(noticeTimer);
  noticeTimer = setTimeout(() => { notice.hidden = true; }, kind === 'error' ? 12000 : 5000);
}

export function confirmAction(text, okLabel) {
  const dialog = document.getElementById('confirm-dialog');
  document.getElementById('confirm-text').textContent = text;
  document.getElementById('confirm-ok').textContent = okLabel;
  dialog.returnValue = '';
  dialog.showModal();
  return new Promise((resolve) => dialog.addEventListener('close', () => resolve(dialog.returnValue === 'ok'), { once: true }));
}

// Runs a REST action; a failure becomes a notice in words (the page keeps working).
export async function operatorAction(action) {
  try {
    return await action();
  } catch (error) {
    notify(error instanceof ApiError ? error.message : `Unexpected error: ${error.message}`, 'error');
    return undefined;
  }
}
